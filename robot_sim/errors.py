"""Errors raised by the simulated robot.

robot_sim never imports backend, so it carries its own error type with the
same shape as ``backend.petri.errors.NetError``: the element at fault and the
problem, both human-readable.
"""

from __future__ import annotations


class RobotSimError(ValueError):
    """Bad input to the simulated robot, naming the element and the problem.

    Args:
        element: What is wrong (e.g. ``"q_rad"``, ``"joint 3"``, ``"T_base_ee"``).
        problem: Why it is wrong, in a sentence.
    """

    def __init__(self, element: str, problem: str) -> None:
        super().__init__(f"{element}: {problem}")
        self.element = element
        self.problem = problem
