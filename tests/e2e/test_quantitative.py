"""Quantitative results in the editor for the Puma example: the task strings
with R, C and J and the optimal one highlighted, the completion-time
distribution as an SVG chart, the learning curves."""

from __future__ import annotations

import math

from tests.conftest import net_doc, task
from tests.e2e.conftest import analyze, open_editor


def test_task_strings_with_the_optimal_one_highlighted(page, service):
    open_editor(page, service, "#net=puma_pick_and_place")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    analyze(page, "evaluate")
    rows = page.locator('[data-testid="task-strings"] tr[data-string]')
    assert rows.count() >= 1
    js = [float(rows.nth(i).locator("td").nth(3).inner_text()) for i in range(rows.count())]
    assert js[:200] == sorted(js[:200])  # ranked by J, as the service sends them
    optimal = page.locator('[data-testid="task-strings"] tr.optimal')
    assert optimal.count() == 1
    # The highlighted string is the service's best: the least J (J = 1 - R + rho C,
    # eq. 5) of the complete strings; strings cut by the cycle bound, which may
    # rank above it, are marked and are no candidates ...
    best = page.evaluate("window.rtm.analysis.result.result.best")
    assert optimal.get_attribute("data-string") == best["string"]
    assert optimal.get_attribute("data-truncated") == "false"
    j_opt = float(optimal.locator("td").nth(3).inner_text())
    complete = page.locator('[data-testid="task-strings"] tr[data-truncated="false"]')
    assert j_opt == min(
        float(complete.nth(i).locator("td").nth(3).inner_text()) for i in range(complete.count())
    )
    cut = page.locator('[data-testid="task-strings"] tr[data-truncated="true"]')
    for i in range(cut.count()):
        assert cut.nth(i).locator("td").first.inner_text().endswith("…")
    # ... and J = 1 - R + rho C holds on every row shown, with the rho reported.
    rho = page.evaluate("window.rtm.analysis.result.result.rho")
    for i in range(rows.count()):
        r, c, j = (float(rows.nth(i).locator("td").nth(k).inner_text()) for k in (1, 2, 3))
        assert abs(j - (1 - r + rho * c)) < 2e-4


ONE_TASK = net_doc(
    "s>t_go>work>t_ok>ok work>t_err>bad",
    name="one primitive task",
    as_file=True,
    marking={"s": 1},
    roles={"s": "control"},
    tasks=[task("work", ("a", 0.8, 1), ok=["t_ok"], error=["t_err"])],
    interpretation={"goal_marking": {"ok": 1}},
    timing={
        "places": {"work": {"rate_per_s": 2.0}},
        "transitions": {"t_go": {"kind": "immediate", "weight": 1}},
    },
    at=("s 60 100, t_go 160 100, work 260 100, t_ok 360 60, t_err 360 140, ok 460 60, bad 460 140"),
)


def test_completion_time_distribution_chart(page, service):
    # One primitive task with an exponential sojourn of rate 2/s and reliability 0.8:
    # T ~ Exp(2), so P(T <= t) = 1 - exp(-2 t) and P(success) = 0.8 (closed forms).
    net = service.api("POST", "/api/nets", ONE_TASK)["id"]
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="work"]')
    analyze(page, "reliability")
    chart = page.get_by_test_id("distribution-chart")
    chart.wait_for()
    assert chart.locator(".axis-label").count() == 2
    assert chart.locator(".tick-label").count() >= 6
    figures = page.get_by_test_id("reliability-figures")
    assert float(figures.locator('[data-figure="P(success)"] td').inner_text()) == 0.8
    assert float(figures.locator('[data-figure="mean completion time (s)"] td').inner_text()) == 0.5
    result = page.evaluate("window.rtm.analysis.result.result")
    assert len(result["cdf"]) == 41  # the grid up to 4 x the mean the editor asked for
    for q in result["cdf"]:
        assert abs(q["p"] - (1 - math.exp(-2 * q["t"]))) < 1e-6
    # The drawn curve has one vertex per grid point, for both series.
    paths = chart.locator("path.series")
    assert paths.count() == 2
    assert paths.first.get_attribute("d").count("L") == 40


def test_learning_curves(page, service):
    open_editor(page, service, "#net=puma_pick_and_place")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    analyze(page, "learn", '{"episodes": 100, "seed": 3}')
    chart = page.get_by_test_id("learning-probabilities-locate")
    chart.wait_for()
    # One curve per alternative primitive action of the task.
    assert chart.locator("path.series").count() == 3
    final = page.evaluate("window.rtm.analysis.result.result.tasks.locate.final.actions")
    assert abs(sum(a["probability"] for a in final) - 1) < 1e-9
    # The reliability estimates (eq. 8) too, one curve per action, ending at
    # each action's final estimate.
    estimates = page.get_by_test_id("learning-estimates-locate")
    assert estimates.locator("path.series").count() == 3
    curve = page.evaluate("window.rtm.analysis.result.result.tasks.locate.curve")
    last = curve[-1]["estimates"]
    assert last == {a["name"]: a["estimate"] for a in final}
