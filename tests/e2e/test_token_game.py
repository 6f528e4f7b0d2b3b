"""The token game in the browser: enabled transitions marked, a click fires
or says why not (input short, inhibitor, condition), event checkboxes,
history with back and forward, seeded random firings, and nothing of the
game in the undo stack or the saved net."""

from __future__ import annotations

import json

from backend.petri.document import document_from_dict
from backend.petri.marking import Marking
from backend.petri.semantics import fire
from tests.conftest import net_doc
from tests.e2e.conftest import node, open_editor

GAME_NET = net_doc(
    "p>t1>q>t2>r>t3>p",
    inhibitors="q>t3",
    name="token game",
    as_file=True,
    marking={"p": 1},
    names={"t1": "Start", "t2": "Finish", "t3": "Again"},
    interpretation={"events": ["go"], "conditions": {"t2": "go"}},
    at="p 80 100, t1 200 100, q 320 100, t2 440 100, r 440 240, t3 200 240",
)


def enabled(page) -> dict[str, str | None]:
    return {t: node(page, t).get_attribute("data-enabled") for t in ("t1", "t2", "t3")}


def tokens(page) -> list[str | None]:
    return [node(page, p).get_attribute("data-tokens") for p in ("p", "q", "r")]


def history(page) -> list[str | None]:
    items = page.get_by_test_id("token-game-history").locator("li")
    return [items.nth(i).get_attribute("data-transition") for i in range(items.count())]


def test_token_game_fires_says_why_and_leaves_nothing_behind(page, service):
    net = service.api("POST", "/api/nets", GAME_NET)
    open_editor(page, service, f"#net={net['id']}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="t3"]')
    assert node(page, "t1").get_attribute("data-enabled") is None  # only in the game
    page.get_by_test_id("btn-token-game").click()
    assert enabled(page) == {"t1": "true", "t2": "false", "t3": "false"}
    assert page.get_by_test_id("btn-undo").is_disabled()
    assert page.get_by_test_id("btn-save").is_disabled()
    why = page.get_by_test_id("token-game-why")
    node(page, "t3").click()
    assert why.inner_text() == "Again cannot fire: place r holds 0 token(s), needs 1"
    node(page, "t1").click()
    assert tokens(page) == ["0", "1", "0"]
    assert enabled(page) == {"t1": "false", "t2": "false", "t3": "false"}
    node(page, "t2").click()
    assert "condition go is false" in why.inner_text()
    assert tokens(page) == ["0", "1", "0"]  # a refused click fires nothing
    page.get_by_test_id("token-event-go").check()
    assert node(page, "t2").get_attribute("data-enabled") == "true"
    node(page, "t2").click()
    assert tokens(page) == ["0", "0", "1"]
    assert node(page, "t3").get_attribute("data-enabled") == "true"
    # The history names transitions by their names, the id on hover.
    items = page.get_by_test_id("token-game-history").locator("li")
    assert [items.nth(i).inner_text() for i in range(3)] == [
        "m0 (initial marking)",
        "Start",
        "Finish",
    ]
    assert items.nth(1).get_attribute("title") == "transition id t1"
    page.get_by_test_id("btn-token-back").click()
    assert tokens(page) == ["0", "1", "0"]
    page.get_by_test_id("btn-token-forward").click()
    assert tokens(page) == ["0", "0", "1"]
    # An inhibitor: with q marked, t3 may not fire although r holds a token.
    page.get_by_test_id("btn-token-back").click()
    page.get_by_test_id("btn-token-back").click()
    page.get_by_test_id("btn-token-forward").click()
    assert tokens(page) == ["0", "1", "0"]
    # Leaving: the initial marking again, no flags, no undo step, the net unchanged.
    page.get_by_test_id("btn-token-game").click()
    assert tokens(page) == ["1", "0", "0"]
    assert node(page, "t1").get_attribute("data-enabled") is None
    assert page.evaluate("window.rtm.stack.undoStack.length") == 0
    assert page.evaluate("window.rtm.stack.isDirty()") is False
    assert service.api("GET", f"/api/nets/{net['id']}")["revision"] == net["revision"]


def test_an_inhibitor_holds_and_random_firings_repeat_with_their_seed(page, service):
    two = json.loads(json.dumps(GAME_NET))
    two["net"]["places"][0]["initial_tokens"] = 2
    net = service.api("POST", "/api/nets", two)
    open_editor(page, service, f"#net={net['id']}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="t3"]')
    page.get_by_test_id("btn-token-game").click()
    page.get_by_test_id("token-event-go").check()
    node(page, "t1").click()
    node(page, "t1").click()
    node(page, "t2").click()
    assert tokens(page) == ["0", "1", "1"]
    assert node(page, "t3").get_attribute("data-enabled") == "false"
    node(page, "t3").click()  # r holds a token, but q is marked
    assert page.get_by_test_id("token-game-why").inner_text() == (
        "Again cannot fire: inhibitor place q holds 1 token(s), must hold fewer than 1"
    )
    page.get_by_test_id("token-random-count").fill("12")
    page.get_by_test_id("token-random-seed").fill("5")
    page.get_by_test_id("btn-token-reset").click()
    page.get_by_test_id("btn-fire-random").click()
    first = history(page)
    assert len(first) == 13  # m0 and 12 firings: with go set the net never dies
    page.get_by_test_id("btn-token-reset").click()
    page.get_by_test_id("btn-fire-random").click()
    assert history(page) == first
    page.get_by_test_id("token-random-seed").fill("6")
    page.get_by_test_id("btn-token-reset").click()
    page.get_by_test_id("btn-fire-random").click()
    assert history(page) != first  # another seed, other draws
    # Every drawn firing was enabled where it was drawn: replayed by the server's rule
    # (fire raises NotEnabled otherwise), ending on the marking the canvas shows.
    doc = document_from_dict(two)
    m = Marking(doc.net.initial_marking())
    for t in history(page)[1:]:
        m = fire(doc.net, m, t)
    assert tokens(page) == [str(m[p]) for p in ("p", "q", "r")]
