"""The one TOML reader of the location, local-process and task files."""

from __future__ import annotations

import doctest
from pathlib import Path
from typing import ClassVar

import pytest
from pydantic import Field

from backend.petri import tomlfile
from backend.petri.errors import NetError
from backend.petri.tomlfile import TomlModel, read_toml, validate_toml


class Entry(TomlModel):
    name: str
    size: int = Field(default=1, ge=1)


class File(TomlModel):
    sections: ClassVar[str] = "[[entry]]"
    entry: list[Entry] = Field(default_factory=list)


def test_doctests() -> None:
    assert doctest.testmod(tomlfile).failed == 0


@pytest.mark.parametrize(
    ("data", "element", "problem"),
    [
        ({"other": 1}, "F.toml: other", "unknown section (expected [[entry]])"),
        ({"entry": [{"name": "a", "colour": 1}]}, "F.toml: entry[a].colour", "unknown key"),
        ({"entry": [{"size": 2}]}, "F.toml: entry[0].name", "name is required"),
        ({"entry": [{"name": "b", "size": 0}]}, "F.toml: entry[b].size", "greater than or equal"),
        ({"entry": {"name": "a"}}, "F.toml: entry", "valid list"),
    ],
)
def test_the_first_error_names_the_element(data: dict, element: str, problem: str) -> None:
    with pytest.raises(NetError) as err:
        validate_toml(File, data, "F.toml")
    assert err.value.element == element and problem in err.value.problem


def test_a_valid_file_is_its_model() -> None:
    assert validate_toml(File, {"entry": [{"name": "a"}]}, "F.toml").entry == [Entry(name="a")]


def test_unreadable_files_name_the_file(tmp_path: Path) -> None:
    cases = {"missing.toml": None, "latin1.toml": b"a = '\xe9'\n", "bad.toml": b"[x\n"}
    problems = []
    for name, content in cases.items():
        if content is not None:
            (tmp_path / name).write_bytes(content)
        with pytest.raises(NetError) as err:
            read_toml(tmp_path / name, "the test file")
        assert err.value.element == str(tmp_path / name)
        problems.append(err.value.problem)
    assert problems[0].startswith("cannot read the test file: ")
    assert "not UTF-8" in problems[1] and problems[2].startswith("invalid TOML")


def test_another_error_class_is_raised_when_asked() -> None:
    class Refused(ValueError):
        def __init__(self, element: str, problem: str) -> None:
            super().__init__(element, problem)

    with pytest.raises(Refused):
        validate_toml(File, {"x": 1}, "F.toml", Refused)
