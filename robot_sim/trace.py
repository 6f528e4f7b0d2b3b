"""The driver's trace: joint states and task frames, one JSON line per sample.

``python -m robot_sim.driver --trace FILE`` records, at the driver's rate
(every control chunk of ``CHUNK_STEPS`` periods while the arm is busy), the
wall-clock time, the simulated time, q, qd, the tool-centre-point and object
frames and the shown label. Lines are buffered and flushed whenever the arm
goes idle (so a finished action's motion is on disk when its status is
reported); past ``max_bytes`` the file is renamed ``FILE.1`` (replacing the
previous one) and a new one begun, so the trace stays bounded.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

from robot_sim.protocol import Pose

DEFAULT_MAX_BYTES = 64 << 20


class TraceWriter:
    """Appends samples to a trace file, rotating it at ``max_bytes``.

    Args:
        path: the trace file (appended to).
        max_bytes: rotate to ``FILE.1`` before the file would pass this size.
        clock: wall-clock seconds of a sample (tests inject one).
    """

    def __init__(
        self,
        path: str | Path,
        max_bytes: int = DEFAULT_MAX_BYTES,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.path = Path(path)
        self._clock = clock
        self.max_bytes = max_bytes
        self._lines: list[str] = []
        self._size = self.path.stat().st_size if self.path.exists() else 0
        self._encode = json.JSONEncoder(separators=(",", ":")).encode

    def sample(
        self,
        t_s: float,
        q_rad: list[float],
        qd_rad_s: list[float],
        frames: dict[str, Pose],
        label: str,
    ) -> None:
        """Keep one sample (written at the next :meth:`flush`)."""
        self._lines.append(
            self._encode(
                {
                    "unix_s": self._clock(),
                    "t_s": t_s,
                    "q_rad": q_rad,
                    "qd_rad_s": qd_rad_s,
                    "frames": frames,
                    "label": label,
                }
            )
            + "\n"
        )

    def flush(self) -> None:
        """Write the kept samples; rotate first when the file is full."""
        if not self._lines:
            return
        text = "".join(self._lines)
        self._lines = []
        if self._size and self._size + len(text) > self.max_bytes and self.path.exists():
            os.replace(self.path, self.path.with_name(self.path.name + ".1"))
            self._size = 0
        with self.path.open("a", encoding="utf-8") as f:
            f.write(text)
        self._size += len(text)
