"""What ``rtm run`` leaves besides its printed records: an XES event log
(``--xes``), CSV rows (``--csv``) and an MCAP recording (``--mcap``, with
the Puma driver's trace when ``--robot-trace`` names it), and the learning
state written back (``--state``).

The records are spooled to a temporary JSON-lines file while the run goes,
then converted by the streaming writers of :mod:`backend.export`, so a
long run costs no memory for its exports.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from pydantic import JsonValue

from backend.commands._common import UsageError
from backend.executor.records import JsonLinesSink
from backend.export import TraceInfo, csv_stream, log_events, mcap_stream, read_trace, xes_stream
from backend.petri.document import NetDocument

# The output options of ``rtm run``: (flag, metavar, help), in --help order.
OUTPUT_FLAGS = (
    ("--xes", "FILE", "write the run's XES event log (IEEE 1849-2016)"),
    ("--csv", "FILE", "write the run's event log as CSV rows"),
    ("--mcap", "FILE", "write an MCAP recording (Foxglove)"),
    (
        "--robot-trace",
        "TRACE",
        "the Puma driver's trace (python -m robot_sim.driver --trace TRACE): joint "
        "states and task frames in the MCAP recording",
    ),
)


def add_output_arguments(p: argparse.ArgumentParser) -> None:
    """The options :meth:`RunOutputs.from_args` reads."""
    for name, metavar, text in OUTPUT_FLAGS:
        p.add_argument(name, metavar=metavar, help=text)


class RunOutputs:
    """Spools a run's records and writes the requested files afterwards.

    Args:
        xes, csv, mcap: output paths (None: not wanted).
        robot_trace: the Puma driver's trace file for the MCAP recording.
    """

    def __init__(
        self,
        xes: str | None = None,
        csv: str | None = None,
        mcap: str | None = None,
        robot_trace: str | None = None,
    ) -> None:
        self.targets = {"xes": xes, "csv": csv, "mcap": mcap}
        self.robot_trace = robot_trace
        if robot_trace is not None and mcap is None:
            raise UsageError("--robot-trace is only used with --mcap FILE")
        for flag, path in self.targets.items():
            if path is not None and not Path(path).resolve().parent.is_dir():
                raise UsageError(f"--{flag} {path}: no such directory")
        self._spool: IO[str] | None = None
        self.sink = None
        if self.wanted:
            # closed by close(), after the run, not at the end of a block
            self._spool = tempfile.TemporaryFile("w+", encoding="utf-8")  # noqa: SIM115
            self.sink = JsonLinesSink(self._spool)

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RunOutputs:
        """The outputs the options of :func:`add_output_arguments` ask for."""
        return cls(args.xes, args.csv, args.mcap, args.robot_trace)

    @property
    def wanted(self) -> bool:
        return any(self.targets.values())

    def _records(self) -> Iterator[dict[str, JsonValue]]:
        assert self._spool is not None
        self._spool.seek(0)
        for line in self._spool:
            if line.strip():
                yield json.loads(line)

    def write(self, doc: NetDocument, info: TraceInfo) -> list[str]:
        """Write every requested file (each atomically); returns their paths."""
        written = []
        for fmt, path in self.targets.items():
            if path is None:
                continue
            if fmt == "mcap":
                robot = (
                    read_trace(self.robot_trace, info.origin_unix_s) if self.robot_trace else None
                )
                chunks: Iterator[bytes] = mcap_stream(
                    self._records(), doc, info.origin_unix_s, robot
                )
            else:
                stream = xes_stream if fmt == "xes" else csv_stream
                text = stream([(info, log_events(self._records(), info.origin_unix_s))])
                chunks = (c.encode("utf-8") for c in text)
            atomic_write(path, chunks)
            written.append(path)
        return written

    def close(self) -> None:
        if self._spool is not None:
            self._spool.close()


def atomic_write(path: str, chunks: Iterator[bytes]) -> None:
    target = Path(path)
    tmp = target.with_name(target.name + ".tmp")
    try:
        with tmp.open("wb") as f:
            for c in chunks:
                f.write(c)
        os.replace(tmp, target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"{path}: cannot write ({err.strerror})") from None
    except BaseException:  # bad input found while streaming: leave no half-written file
        tmp.unlink(missing_ok=True)
        raise
