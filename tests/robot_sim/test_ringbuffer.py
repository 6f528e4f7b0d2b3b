"""Ring buffer semantics: FIFO, overrun rejection, underrun hold."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from robot_sim import ReadStatus, Reference, RingBuffer, RobotSimError, WriteStatus


def _ref(k: float, last: bool = False) -> Reference:
    return Reference(np.full(3, k), np.full(3, 10 * k), np.full(3, 100 * k), last=last)


def test_fifo_order_and_wraparound() -> None:
    rb = RingBuffer(3, capacity=4)
    seen = []
    for k in range(10):  # wraps the storage twice
        assert rb.write(_ref(k)) is WriteStatus.OK
        ref, status = rb.read()
        assert status is ReadStatus.OK
        seen.append(ref.q_rad[0])
        np.testing.assert_allclose(ref.qd_rad_s, 10 * k)
        np.testing.assert_allclose(ref.qdd_rad_s2, 100 * k)
    assert seen == list(range(10))
    for k in range(4):
        rb.write(_ref(k))
    assert [rb.read()[0].q_rad[0] for _ in range(4)] == [0, 1, 2, 3]


def test_overrun_rejects_and_never_overwrites() -> None:
    rb = RingBuffer(3, capacity=3)
    for k in range(3):
        assert rb.write(_ref(k)) is WriteStatus.OK
    assert rb.free == 0
    assert rb.write(_ref(99)) is WriteStatus.FULL
    assert rb.write(_ref(98), timeout_s=0.01) is WriteStatus.FULL
    assert rb.rejected_writes == 2
    assert [rb.read()[0].q_rad[0] for _ in range(3)] == [0, 1, 2]


def test_blocking_write_waits_for_the_consumer() -> None:
    rb = RingBuffer(3, capacity=1)
    rb.write(_ref(1))
    result: list[WriteStatus] = []
    t = threading.Thread(target=lambda: result.append(rb.write(_ref(2), timeout_s=5.0)))
    t.start()
    first, _ = rb.read()  # frees the slot and wakes the producer
    t.join(timeout=5.0)
    assert result == [WriteStatus.OK]
    assert first.q_rad[0] == 1
    assert rb.read()[0].q_rad[0] == 2


def test_underrun_holds_last_reference_and_counts() -> None:
    rb = RingBuffer(3, capacity=4, q_hold_rad=np.array([0.5, 0.5, 0.5]))
    ref, status = rb.read()
    assert status is ReadStatus.IDLE  # nothing streamed yet: not a fault
    np.testing.assert_allclose(ref.q_rad, 0.5)
    rb.write(_ref(1))
    rb.write(_ref(2))
    rb.read()
    rb.read()
    ref, status = rb.read()  # stream without end marker ran dry
    assert status is ReadStatus.UNDERRUN
    np.testing.assert_allclose(ref.q_rad, 2)
    np.testing.assert_allclose(ref.qd_rad_s, 0)
    np.testing.assert_allclose(ref.qdd_rad_s2, 0)
    assert rb.underruns == 1
    rb.read()
    assert rb.underruns == 2


def test_end_marker_makes_empty_buffer_idle() -> None:
    rb = RingBuffer(3, capacity=4)
    rb.write(_ref(1))
    rb.write(_ref(2, last=True))
    rb.read()
    ref, status = rb.read()
    assert status is ReadStatus.OK and ref.last
    ref, status = rb.read()
    assert status is ReadStatus.IDLE
    np.testing.assert_allclose(ref.q_rad, 2)
    assert rb.underruns == 0


def test_clear_drops_unread() -> None:
    rb = RingBuffer(3, capacity=4)
    rb.write(_ref(1))
    rb.write(_ref(2))
    assert rb.clear(q_hold_rad=np.zeros(3)) == 2
    assert len(rb) == 0
    assert rb.read()[1] is ReadStatus.IDLE


def test_bad_construction() -> None:
    with pytest.raises(RobotSimError, match="capacity"):
        RingBuffer(3, capacity=0)
    with pytest.raises(RobotSimError, match="q_hold_rad"):
        RingBuffer(3, capacity=2, q_hold_rad=np.zeros(2))
