"""How a motion action judges its arrival (robot_sim/actions/_common.arrive).

The paper's three exits (II.B): an error when the motion failed (event
``fault``), a failure when the arm arrived but missed the specification
(execution may proceed), a success otherwise; the cost is the simulated
time the action took. A fake RSI whose clock the motions advance stands in
for the driver, so each exit and its message are checked exactly.
"""

from __future__ import annotations

import pytest

from robot_sim.actions import _common


class ClockRsi:
    """The one RSI call arrive makes: ``state()["t_s"]``."""

    def __init__(self, t_s: float) -> None:
        self.t_s = t_s

    def state(self) -> dict[str, float]:
        return {"t_s": self.t_s}


def _arrive(rsi: ClockRsi, motions, miss) -> tuple[tuple[str, float | None, str | None], list]:
    report = _common.Report()
    outcome = _common.arrive(rsi, report, "approach", 10.0, motions, "at_object", miss)  # type: ignore[arg-type]
    return outcome, report.events


def test_a_failed_motion_is_an_error_with_the_fault_event(capsys) -> None:
    rsi = ClockRsi(10.0)

    def motions():
        rsi.t_s = 10.4
        raise _common.MotionFailed("fault: joint 0 stalled")

    outcome, events = _arrive(rsi, motions, _common.tcp_miss(0.01, "the grasp pose"))
    assert outcome == ("error", pytest.approx(0.4), "approach: fault: joint 0 stalled")
    assert events == ["fault"]
    assert '{"event": "fault"}' in capsys.readouterr().out


def test_an_arrival_beyond_tolerance_is_a_failure_naming_the_distance() -> None:
    rsi = ClockRsi(10.0)

    def motions():
        rsi.t_s = 11.5
        return {"tcp_error_m": 0.0123, "q_error_rad": 0.0}

    outcome, events = _arrive(rsi, motions, _common.tcp_miss(0.01, "the grasp pose"))
    assert outcome == ("failure", pytest.approx(1.5), "approach: TCP 12.3 mm from the grasp pose")
    assert events == ["at_object"]  # arrived: the event is reported either way


def test_an_arrival_within_tolerance_is_a_success() -> None:
    rsi = ClockRsi(10.0)

    def motions():
        rsi.t_s = 12.0
        return {"tcp_error_m": 0.01, "q_error_rad": 0.0}  # at the bound: within

    outcome, events = _arrive(rsi, motions, _common.tcp_miss(0.01, "the grasp pose"))
    assert outcome == ("success", pytest.approx(2.0), None)
    assert events == ["at_object"]


def test_joint_misses_are_measured_in_radians() -> None:
    miss = _common.joints_miss(0.02, "home")
    assert miss({"q_error_rad": 0.03}) == "joints 0.0300 rad from home"  # type: ignore[typeddict-item]
    assert miss({"q_error_rad": 0.02}) is None  # type: ignore[typeddict-item]
