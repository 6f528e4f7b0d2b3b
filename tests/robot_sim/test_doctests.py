"""The examples in robot_sim's docstrings run and print what they claim."""

from __future__ import annotations

import doctest

import pytest

import robot_sim.puma560
import robot_sim.trajectory


@pytest.mark.parametrize("module", [robot_sim.puma560, robot_sim.trajectory])
def test_docstring_examples(module: object) -> None:
    result = doctest.testmod(module, verbose=False)
    assert result.attempted > 0
    assert result.failed == 0
