"""The driver's trace file: samples written on flush, rotated to FILE.1 past
its size limit, and read back oldest first by the exporter's reader (a line
cut by a killed driver is skipped)."""

from __future__ import annotations

from pathlib import Path

from backend.export import read_trace
from robot_sim.trace import TraceWriter

EYE = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]


def test_samples_rotate_and_read_back_in_order(tmp_path: Path) -> None:
    path = tmp_path / "trace.jsonl"
    ticks = iter(range(1_000, 2_000))
    w = TraceWriter(path, max_bytes=2_000, clock=lambda: float(next(ticks)))
    for k in range(30):
        w.sample(0.005 * k, [0.01 * k] * 6, [0.0] * 6, {"tcp": EYE}, "move")
        if k % 5 == 4:
            w.flush()
    assert path.with_name("trace.jsonl.1").exists()  # 30 samples of ~350 bytes passed 2 kB
    samples = list(read_trace(path))
    times = [s.t_s for s in samples]
    assert times == sorted(times) and len(samples) < 30  # the oldest file was dropped
    assert samples[-1].q_rad == [0.29] * 6 and samples[-1].frames["tcp"] == EYE
    with path.open("a", encoding="utf-8") as f:
        f.write('{"unix_s": 1.0, "t_s"')  # cut mid-line
    assert len(list(read_trace(path))) == len(samples)
    later = list(read_trace(path, start_unix_s=samples[-3].unix_s))
    assert [s.t_s for s in later] == times[-3:]
    assert path.stat().st_size <= 2_000 + 40  # rotated before passing the limit (+ the cut line)
