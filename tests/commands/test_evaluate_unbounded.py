"""``rtm evaluate`` on an unbounded net: refused (exit 2) naming the unbounded
places, or, with ``--allow-unbounded``, the language cut by the cycle bound
marked as truncated in text and JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.cli import main
from tests.conftest import net_doc, task

# t_work: a -> a + c, so c grows without bound (omega in the coverability
# tree, by hand: m0 = (a=1, c=0), after t_work (1, 1) covers (1, 0) strictly
# on c); t_done ends the task.
UNBOUNDED = net_doc(
    "a>t_work>a a>t_work>c a>t_done>end",
    name="pile up",
    marking={"a": 1},
    tasks=[task("a", ("work", 0.9, 1.0), ok=["t_work"], fail=["t_done"])],
)


@pytest.fixture
def net(tmp_path: Path) -> Path:
    path = tmp_path / "unbounded.json"
    path.write_text(json.dumps(UNBOUNDED), encoding="utf-8")
    return path


def test_an_unbounded_net_is_refused_naming_its_places(
    net: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", str(net)]) == 2
    err = capsys.readouterr().err
    assert "unbounded" in err and "place(s) c " in err and "--allow-unbounded" in err


def test_allow_unbounded_marks_the_language_truncated(
    net: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", str(net), "--allow-unbounded", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["unbounded_places"] == ["c"] and out["truncated_language"] is True
    assert any(s["truncated"] for s in out["strings"])
    assert main(["evaluate", str(net), "--allow-unbounded"]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0].startswith("unbounded net (place(s) c)")
    assert "truncated by the cycle bound 2" in text


def test_a_bounded_net_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    fig1a = Path(__file__).resolve().parents[2] / "nets" / "examples" / "fig1a.json"
    assert main(["evaluate", str(fig1a), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["unbounded_places"] == [] and out["truncated_language"] is False
