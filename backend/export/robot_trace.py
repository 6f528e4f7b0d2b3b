"""The Puma driver's trace: joint states and task frames at the driver's rate.

``python -m robot_sim.driver --trace FILE`` appends one JSON line per
control chunk while the arm moves (``TraceSample``); when the file passes
its size limit it is renamed ``FILE.1`` (the one before is dropped) and a
new one begun. :func:`read_trace` reads both, oldest first, so a run's
recording finds its samples by time.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError


class TraceSample(BaseModel):
    """One sample of the driver's trace.

    Attributes:
        unix_s: wall-clock time of the sample (aligns it with run records).
        t_s: the simulation's time.
        q_rad: joint angles.
        qd_rad_s: joint velocities.
        frames: task frames, name -> 4 x 4 homogeneous transform in the
            world frame (robot base), row-major nested lists, metres.
        label: the primitive action the driver shows.
    """

    model_config = ConfigDict(extra="ignore", frozen=True)

    unix_s: float
    t_s: float
    q_rad: list[float]
    qd_rad_s: list[float]
    frames: dict[str, list[list[float]]] = Field(default_factory=dict)
    label: str | None = None


def trace_files(path: str | Path) -> list[Path]:
    """The trace's files, oldest first (``FILE.1`` before ``FILE``), existing only."""
    p = Path(path)
    return [f for f in (p.with_name(p.name + ".1"), p) if f.is_file()]


def read_trace(path: str | Path, start_unix_s: float = float("-inf")) -> Iterator[TraceSample]:
    """Samples at or after ``start_unix_s``, in time order; malformed lines are skipped
    (a line cut by the driver's death is the only kind a trace can hold)."""
    for f in trace_files(path):
        with f.open("r", encoding="utf-8", errors="replace") as lines:
            for line in lines:
                try:
                    sample = TraceSample.model_validate(json.loads(line))
                except (json.JSONDecodeError, ValidationError):
                    continue
                if sample.unix_s >= start_unix_s:
                    yield sample
