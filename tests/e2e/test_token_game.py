"""The token game in the browser: enabled transitions marked, a click fires
or says why not (input short, inhibitor, condition), event checkboxes,
history with back and forward, seeded random firings, and nothing of the
game in the undo stack or the saved net."""

from __future__ import annotations

import json
import math

from backend.petri.document import document_from_dict
from backend.petri.marking import Marking
from backend.petri.semantics import fire
from tests.conftest import net_doc
from tests.e2e.conftest import canvas_point, node, open_editor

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


def open_game_net(page, service, tokens_in_p: int) -> dict:
    """GAME_NET with `tokens_in_p` tokens in p, saved in the service and open in the editor."""
    doc = json.loads(json.dumps(GAME_NET))
    doc["net"]["places"][0]["initial_tokens"] = tokens_in_p
    net = service.api("POST", "/api/nets", doc)
    open_editor(page, service, f"#net={net['id']}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="t3"]')
    return doc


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
    two = open_game_net(page, service, tokens_in_p=2)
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
    # The list grows a page of lines at a time (its scroller keeps its size
    # between pages); scrolled to its end, the newest firing is in view.
    scroller = page.locator(".token-history-scroll")
    content, view = scroller.evaluate(
        "(s) => { s.scrollTop = s.scrollHeight; return [s.scrollHeight, s.clientHeight]; }"
    )
    assert content % view == 0 and content >= 2 * view
    newest = page.get_by_test_id("token-game-history").locator("li").last.bounding_box()
    shown = scroller.bounding_box()
    assert (
        shown["y"] <= newest["y"] and newest["y"] + newest["height"] <= shown["y"] + shown["height"]
    )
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


# Where the overlays are drawn on the screen beside the nodes they stand for: the
# token game's mark of each transition (layer-game) and the token dots of each
# place (layer-tokens) are separate SVG layers, so they must follow the nodes
# through firings, zoom, pan and drags on their own.
OVERLAY_JS = """() => {
  const canvas = document.querySelector('[data-testid=canvas]');
  const centre = (e) => { const r = e.getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; };
  const out = { transitions: {}, places: {} };
  for (const g of canvas.querySelectorAll('[data-kind=transition]')) {
    const marks = [...canvas.querySelectorAll(`.game-enabled[data-transition="${g.dataset.id}"]`)];
    out.transitions[g.dataset.id] = { enabled: g.getAttribute('data-enabled'), marks: marks.map(centre), shape: centre(g.querySelector('.shape')) };
  }
  for (const g of canvas.querySelectorAll('[data-kind=place]')) {
    const groups = [...canvas.querySelectorAll(`.tokens[data-place="${g.dataset.id}"]`)];
    const shape = g.querySelector('.shape');
    out.places[g.dataset.id] = { tokens: g.getAttribute('data-tokens'), groups: groups.length,
      dots: groups.flatMap((t) => [...t.querySelectorAll('circle.token')].map(centre)),
      shape: centre(shape), radius: shape.getBoundingClientRect().width / 2 };
  }
  return out;
}"""


def overlay_mismatches(page, game: bool) -> list[str]:
    """What the overlays show that the nodes' data-enabled / data-tokens do not say."""
    seen = page.evaluate(OVERLAY_JS)
    bad = []
    for t, s in seen["transitions"].items():
        want = 1 if s["enabled"] == "true" else 0
        if not game and s["enabled"] is not None:
            bad.append(f"{t}: data-enabled outside the game")
        if len(s["marks"]) != want:
            bad.append(f"{t}: {len(s['marks'])} mark(s), data-enabled={s['enabled']}")
        bad += [
            f"{t}: mark at {m}, shape at {s['shape']}"
            for m in s["marks"]
            if math.dist(m, s["shape"]) > 0.5
        ]
    for p, s in seen["places"].items():
        n = int(s["tokens"])
        if s["groups"] != 1 or len(s["dots"]) != (n if n <= 4 else 0):
            bad.append(f"{p}: {len(s['dots'])} dot(s) in {s['groups']} group(s), data-tokens={n}")
        bad += [
            f"{p}: dot at {d} outside the place at {s['shape']}"
            for d in s["dots"]
            if math.dist(d, s["shape"]) > s["radius"]
        ]
    return bad


def assert_no_mismatch(page) -> None:
    assert overlay_mismatches(page, game=False) == []


def drag(page, node_id: str, dx: float, dy: float, check=None) -> None:
    """Drag a node by (dx, dy) screen pixels; `check` runs with the pointer still down."""
    box = node(page, node_id).locator(".shape").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 6):
        page.mouse.move(x + dx * i / 5, y + dy * i / 5)
    if check:
        check()
    page.mouse.up()


def test_the_overlays_follow_the_nodes_through_firings_zoom_pan_and_drags(page, service):
    open_game_net(page, service, tokens_in_p=2)
    assert overlay_mismatches(page, game=False) == []
    page.get_by_test_id("btn-token-game").click()
    page.get_by_test_id("token-event-go").check()
    node(page, "t1").click()
    node(page, "t2").click()
    assert tokens(page) == ["1", "0", "1"]
    assert overlay_mismatches(page, game=True) == []
    # Zoom about a point and pan with the middle button: every layer moves alike.
    page.mouse.move(*canvas_point(page, 300, 200))
    page.mouse.wheel(0, -400)
    page.mouse.move(*canvas_point(page, 100, 100))
    page.mouse.down(button="middle")
    page.mouse.move(*canvas_point(page, 160, 140), steps=4)
    page.mouse.up(button="middle")
    assert page.evaluate("window.rtm.viewport.view.k") > 1.2
    node(page, "t3").click()
    assert tokens(page) == ["2", "0", "0"]
    assert overlay_mismatches(page, game=True) == []
    # Out of the game, drag places and a transition: the dots follow during the drag and after.
    page.get_by_test_id("btn-token-game").click()
    page.get_by_test_id("tool-select").click()
    drag(page, "p", 90, 70, check=lambda: assert_no_mismatch(page))
    drag(page, "t1", -40, 120)
    assert page.evaluate("window.rtm.stack.undoStack.length") == 2
    assert overlay_mismatches(page, game=False) == []
    page.get_by_test_id("btn-token-game").click()
    assert enabled(page)["t1"] == "true"
    node(page, "t1").click()
    assert overlay_mismatches(page, game=True) == []
    page.get_by_test_id("btn-token-game").click()
    page.keyboard.press("Control+z")  # t1 back where it was: marked there in the game
    page.get_by_test_id("btn-token-game").click()
    assert overlay_mismatches(page, game=True) == []
