"""Frontend speed in headless Debian chromium, against its targets.

1. Open and render a net of 1,000 places and 1,000 transitions (the MCC
   Philosophers net with n = 200, laid out on a grid as a saved net is):
   JSON text -> document -> SVG drawn and one frame painted. Target < 1 s.
   Also: the automatic layout (ELK, layered) of a net of 1,000 nodes (the
   Philosophers net with n = 100) without positions, beside the open and
   render of that net with positions in the same run. Target < 3 s.
2. Drag a node in that net: pointer moves dispatched once per animation
   frame for 3 s; frames per second and the time each move costs. Target > 30 fps.
3. Marking updates: 200 run records per second (each a firing with the
   full marking after it) for 5 s through the monitor's reducer and renderer,
   the whole net in view (fit) and at zoom 1; the backlog (records received
   but not yet drawn) is sampled every frame and its growth fitted by least
   squares. Target: no growing backlog.

4. Token game: a firing on that net (a click's work: the rule, the places
   and transitions it touches repainted, the history entry), timed alone and
   up to the frame painted after it, beside an empty frame of the same run.
   And measured as the browser's own trace sees it (Chrome DevTools
   Protocol, Tracing): a real mouse click on an enabled transition, the
   main thread's work from the pointer going down to the end of the frame
   painted after it (the sum of its tasks: script, style, layout, paint),
   beside the same for a click on the empty canvas. Target < 16 ms.

5. The run timeline (a Gantt chart) of a 10,000-record run drawn from
   scratch, up to the frame painted; beside it the same for 1,000 records
   (the ratio shows how it scales). Target < 1 s.
6. Live timeline: 200 records/s (dispatches and finishes on four task
   servers, a pause now and then) for 5 s through the monitor (reducer,
   canvas, log, timeline), frames per second counted by requestAnimationFrame,
   beside the frame rate of the same page with no records. Target >= 30 fps.

Run: python bench/bench_frontend.py   (needs chromium and playwright==1.66.0)
"""

from __future__ import annotations

import functools
import json
import os
import statistics
import sys
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.netgen import philosophers_arcs  # noqa: E402

ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def philosophers_document(n: int, positions: bool) -> dict:
    places, m0, trans = philosophers_arcs(n)
    arcs = [{"source": p, "target": t} for t, ins, _ in trans for p in ins]
    arcs += [{"source": t, "target": p} for t, _, outs in trans for p in outs]
    doc = {
        "format": "rtm-net",
        "version": 1,
        "name": f"Philosophers n={n}",
        "net": {
            "places": [{"id": p, "initial_tokens": m0.get(p, 0)} for p in places],
            "transitions": [{"id": t} for t, _, _ in trans],
            "arcs": arcs,
        },
    }
    if positions:
        ids = places + [t for t, _, _ in trans]
        cols = 50
        doc["layout"] = {
            "nodes": {
                i: {"x": 60 + 80 * (k % cols), "y": 60 + 80 * (k // cols)}
                for k, i in enumerate(ids)
            }
        }
    return doc


class Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


OPEN_JS = """async (text) => {
  const { normalizeDocument, needsLayout } = await import('./src/core/model.js');
  const t0 = performance.now();
  const doc = normalizeDocument(JSON.parse(text));
  const lay = needsLayout(doc);
  window.rtm.setDocument(doc, { netId: null, revision: null, fit: !lay });
  const t1 = performance.now();
  if (lay) await window.rtm.autoLayout();
  const t2 = performance.now();
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  return { ms: performance.now() - t0, layout_ms: t2 - t1, drawn: document.querySelectorAll('[data-testid=canvas] [data-kind]').length };
}"""

DRAG_JS = """async (seconds) => {
  const app = window.rtm;
  app.setTool('select');
  app.setView({ k: 1, x: 0, y: 0 });
  const svg = document.querySelector('[data-testid=canvas]');
  const target = svg.querySelector('[data-id="Eat_100"]');
  const r = svg.getBoundingClientRect();
  const n = app.renderer.nodeAt('Eat_100');
  const x0 = r.left + n.x, y0 = r.top + n.y;
  const opts = (x, y) => ({ bubbles: true, clientX: x, clientY: y, pointerId: 7, button: 0, buttons: 1 });
  target.dispatchEvent(new PointerEvent('pointerdown', opts(x0, y0)));
  const costs = [];
  let frames = 0;
  const t0 = performance.now();
  await new Promise((done) => {
    const step = () => {
      const t = performance.now() - t0;
      if (t > seconds * 1000) return done();
      const a = performance.now();
      const dx = 200 * Math.sin(t / 300), dy = 120 * Math.cos(t / 400);
      svg.dispatchEvent(new PointerEvent('pointermove', opts(x0 + dx, y0 + dy)));
      costs.push(performance.now() - a);
      frames += 1;
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  });
  const elapsed = performance.now() - t0;
  svg.dispatchEvent(new PointerEvent('pointerup', opts(x0 + 10, y0 + 10)));
  costs.sort((a, b) => a - b);
  return { fps: frames / (elapsed / 1000), median_ms: costs[costs.length >> 1], p95_ms: costs[Math.floor(costs.length * 0.95)], undo_steps: app.stack.undoStack.length };
}"""

MARKING_JS = """async ([rate, seconds, view]) => {
  const app = window.rtm;
  if (view === 'fit') app.fit();
  else app.setView({ k: 1, x: 0, y: 0 });
  const mon = app.monitor;
  mon.runId = 'bench';
  mon.state = (await import('./src/core/reducer.js')).initialRunState();
  mon.renderedLast = -1;
  mon.renderedCount = 0;
  mon.log.textContent = '';
  app.setMode('monitor');
  mon.onMessage({ type: 'snapshot', marking: {}, enabled: [], running: [], last_seq: -1, state: 'running' });
  const places = app.doc.net.places.map((p) => p.id);
  let marking = Object.fromEntries(app.doc.net.places.map((p) => [p.id, p.initial_tokens]));
  let seq = 0;
  const backlog = [];
  const drawn = () => Number(document.querySelector('[data-testid=run-state]').textContent.split('seq ')[1]);
  const t0 = performance.now();
  let busy = 0;
  await new Promise((done) => {
    const tick = () => {
      const t = performance.now() - t0;
      const due = Math.min(Math.floor((t / 1000) * rate), rate * seconds);
      const a = performance.now();
      while (seq < due) {
        const p = places[(seq * 7919) % places.length];
        const q = places[(seq * 104729 + 13) % places.length];
        marking = { ...marking, [p]: marking[p] + 1, [q]: Math.max(0, marking[q] - 1) };
        mon.onMessage({ type: 'record', record: { seq, t: t / 1000, type: 'fired', transition: 'End_1', marking_after: marking } });
        seq += 1;
      }
      busy += performance.now() - a;
      backlog.push([t / 1000, seq - 1 - drawn()]);
      if (seq >= rate * seconds) return setTimeout(done, 100);
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  const shown = Object.fromEntries(app.doc.net.places.map((p) => [p.id, Number(document.querySelector(`[data-testid=canvas] [data-id="${p.id}"]`).getAttribute('data-tokens'))]));
  const same = app.doc.net.places.every((p) => shown[p.id] === marking[p.id]);
  // Growth of the backlog: least-squares slope of backlog against time (records/s); ~0 = no backlog building up.
  const n = backlog.length;
  const mt = backlog.reduce((a, [t]) => a + t, 0) / n;
  const mb = backlog.reduce((a, [, b]) => a + b, 0) / n;
  const slope = backlog.reduce((a, [t, b]) => a + (t - mt) * (b - mb), 0) / backlog.reduce((a, [t]) => a + (t - mt) ** 2, 0);
  const half = n >> 1;
  const maxOf = (xs) => Math.max(...xs.map(([, b]) => b));
  return { sent: seq, seconds: seconds, final_drawn_equals_sent: same, last_drawn_seq: drawn(), frames_per_s: n / seconds,
           backlog_mean: mb, backlog_first_half_max: maxOf(backlog.slice(0, half)), backlog_second_half_max: maxOf(backlog.slice(half)),
           backlog_growth_records_per_s: slope, reduce_ms_per_record: busy / seq };
}"""


TOKEN_JS = """async (n) => {
  const app = window.rtm;
  app.monitor.runId = null; // out of the marking benchmark's pretend run
  app.setMode('edit');
  app.actions.run('token-game.enter');
  const game = app.tokenGame;
  const frame = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  const sync = [], painted = [], empty = [];
  for (let i = 0; i < n; i += 1) {
    const a = performance.now();
    await frame();
    empty.push(performance.now() - a);
    const en = game.game.enabled();
    const t = en[(i * 7919) % en.length];
    const t0 = performance.now();
    game.fireTransition(t);
    sync.push(performance.now() - t0);
    await frame();
    painted.push(performance.now() - t0);
  }
  const steps = game.game.steps.length;
  app.actions.run('token-game.leave');
  const q = (xs, f) => { const s = [...xs].sort((x, y) => x - y); return s[Math.min(s.length - 1, Math.floor(s.length * f))]; };
  return { firings: steps, fire_ms_median: q(sync, 0.5), fire_ms_p95: q(sync, 0.95),
           fire_to_paint_ms_median: q(painted, 0.5), fire_to_paint_ms_p95: q(painted, 0.95),
           empty_frame_ms_median: q(empty, 0.5), empty_frame_ms_p95: q(empty, 0.95) };
}"""


# An enabled transition inside the canvas (screen centre of its hit box), the i-th of them.
PICK_JS = """(i) => {
  const c = document.querySelector('[data-testid=canvas]').getBoundingClientRect();
  const inside = [...document.querySelectorAll('[data-testid=canvas] [data-kind=transition][data-enabled=true]')]
    .map((g) => g.querySelector('.hit').getBoundingClientRect())
    .filter((r) => r.left > c.left + 4 && r.right < c.right - 4 && r.top > c.top + 4 && r.bottom < c.bottom - 4);
  const r = inside[(i * 7919) % inside.length];
  return r ? { x: r.left + r.width / 2, y: r.top + r.height / 2, steps: window.rtm.tokenGame.game.steps.length } : null;
}"""

TRACE_CATEGORIES = "devtools.timeline,disabled-by-default-devtools.timeline,toplevel"
TASKS = ("RunTask", "ThreadControllerImpl::RunTask")
PHASES = {
    "script": ("EventDispatch", "FunctionCall", "FireAnimationFrame", "TimerFire"),
    "style": ("UpdateLayoutTree",),
    "layout": ("Layout",),
    "paint": ("PrePaint", "Paint", "Layerize", "UpdateLayer", "Commit"),
}


def _main_thread_work(events: list[dict]) -> list[dict]:
    """Per click in the trace: the renderer main thread's busy time from the
    pointerdown's dispatch to the end of the first frame committed after the
    click (the sum of its top-level tasks, clipped to that window), and the
    part of it each phase took (PHASES, outermost events only)."""
    names = {
        (e["pid"], e["tid"]): e["args"]["name"]
        for e in events
        if e.get("ph") == "M" and e.get("name") == "thread_name"
    }
    main = [k for k, v in names.items() if v == "CrRendererMain"]
    timed = [e for e in events if e.get("ph") == "X" and (e["pid"], e["tid"]) in main]
    dispatch = sorted(
        (e for e in timed if e["name"] == "EventDispatch"),
        key=lambda e: e["ts"],
    )
    kind = lambda e: e.get("args", {}).get("data", {}).get("type")  # noqa: E731
    out = []
    for click in (e for e in dispatch if kind(e) == "click"):
        downs = [e for e in dispatch if kind(e) == "pointerdown" and e["ts"] <= click["ts"]]
        start = downs[-1]["ts"]
        commits = [e for e in timed if e["name"] == "Commit" and e["ts"] > click["ts"]]
        if not commits:
            continue
        end = commits[0]["ts"] + commits[0]["dur"]
        tasks = _outermost(
            e for e in timed if e["name"] in TASKS and e["ts"] + e["dur"] > start and e["ts"] < end
        )
        busy = sum(min(end, e["ts"] + e["dur"]) - max(start, e["ts"]) for e in tasks)
        phase_ms = {
            phase: sum(
                e["dur"]
                for e in _outermost(
                    e for e in timed if e["name"] in which and start <= e["ts"] < end
                )
            )
            / 1000
            for phase, which in PHASES.items()
        }
        out.append({"busy_ms": busy / 1000, "window_ms": (end - start) / 1000, **phase_ms})
    return out


def _outermost(events) -> list[dict]:
    """The events not inside another of them (a task inside a task counts once)."""
    out, reach = [], -1
    for e in sorted(events, key=lambda e: (e["ts"], -e["dur"])):
        if e["ts"] >= reach:
            out.append(e)
            reach = e["ts"] + e["dur"]
    return out


def token_game_trace(page, clicks: int) -> dict:
    """Real clicks on enabled transitions (and, as the peer, on the empty canvas), traced."""
    # At zoom 1 over the first rows of transitions (the grid puts the 1,000 places first).
    page.evaluate(
        "(() => { const t = window.rtm.doc.net.transitions[0].id;"
        " const p = window.rtm.doc.layout.nodes[t]; window.rtm.setView({ k: 1, x: 40 - p.x, y: 60 - p.y }); })()"
    )
    page.evaluate("window.rtm.actions.run('token-game.enter')")
    cdp = page.context.new_cdp_session(page)
    events: list[dict] = []
    done = threading.Event()
    cdp.on("Tracing.dataCollected", lambda m: events.extend(m["value"]))
    cdp.on("Tracing.tracingComplete", lambda m: done.set())

    def traced(where) -> list[dict]:
        events.clear()
        done.clear()
        cdp.send("Tracing.start", {"categories": TRACE_CATEGORIES, "transferMode": "ReportEvents"})
        page.wait_for_timeout(200)
        for i in range(clicks):
            at = where(i)
            page.wait_for_timeout(
                120
            )  # the page idle before the click, so its window holds only the click
            page.mouse.click(at["x"], at["y"])
            page.wait_for_timeout(120)
        cdp.send("Tracing.end")
        while not done.is_set():
            page.wait_for_timeout(50)
        return _main_thread_work(events)

    before = page.evaluate("window.rtm.tokenGame.game.steps.length")
    fired = traced(lambda i: page.evaluate(PICK_JS, i))
    steps = page.evaluate("window.rtm.tokenGame.game.steps.length") - before
    box = page.evaluate(
        "(() => { const r = document.querySelector('[data-testid=canvas]').getBoundingClientRect();"
        " return { x: r.right - 30, y: r.bottom - 30 }; })()"
    )
    empty = traced(lambda i: box)
    page.evaluate("window.rtm.actions.run('token-game.leave')")
    cdp.detach()

    def summary(rows: list[dict]) -> dict:
        med = lambda k: statistics.median(r[k] for r in rows)  # noqa: E731
        return {
            "clicks_traced": len(rows),
            "main_thread_ms_median": med("busy_ms"),
            "main_thread_ms_max": max(r["busy_ms"] for r in rows),
            **{f"{p}_ms_median": med(p) for p in PHASES},
            "window_ms_median": med("window_ms"),
        }

    return {
        "firings": steps,
        "click_on_transition": summary(fired),
        "peer_click_on_empty_canvas": summary(empty),
    }


RECORDS_JS = """
function runRecords(n, t0 = 0, first = 1) {
  const servers = ['arm', 'vision', 'puma', 'gripper'];
  const recs = [];
  let seq = first;
  let t = t0;
  let k = 0;
  const open = [];
  while (recs.length < n) {
    t += 0.01;
    if (k % 100 === 99) recs.push({ seq: seq++, t, type: k % 200 === 199 ? 'resumed' : 'paused', who: 'bench', why: 'bench' });
    else if (open.length < 4 && k % 2 === 0) {
      const rid = `r:${k}`;
      open.push(rid);
      recs.push({ seq: seq++, t, type: 'dispatched', place: `p${k % 7}`, action: `a${k % 3}`, server: servers[k % 4], request_id: rid });
    } else if (open.length) {
      const rid = open.shift();
      recs.push({ seq: seq++, t, type: 'action_finished', place: 'p', request_id: rid, action: 'a', status: k % 5 ? 'success' : 'error' });
    }
    k += 1;
  }
  return recs;
}
"""

TIMELINE_JS = (
    """async (n) => {
  const { TimelineView } = await import('./src/features/timeline_view.js');
"""
    + RECORDS_JS
    + """
  const recs = runRecords(n);
  const view = new TimelineView({ onBar() {} });
  document.querySelector('[data-testid=monitor]').append(view.el);
  const frame = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  await frame();
  const t0 = performance.now();
  view.add(recs);
  view.render(null);
  view.svg.getBoundingClientRect(); // layout now, inside the timing
  await frame();
  const ms = performance.now() - t0;
  const bars = view.svg.querySelectorAll('rect.tl-bar').length;
  view.el.remove();
  return { records: n, bars, ms };
}"""
)

LIVE_JS = (
    """async ([rate, seconds]) => {
"""
    + RECORDS_JS
    + """
  const app = window.rtm;
  const mon = app.monitor;
  const frames = async (ms) => { let n = 0; const t0 = performance.now();
    await new Promise((done) => { const f = () => { n += 1; if (performance.now() - t0 < ms) requestAnimationFrame(f); else done(); }; requestAnimationFrame(f); });
    return n / (ms / 1000); };
  mon.runId = 'bench-live';
  mon.state = (await import('./src/core/reducer.js')).initialRunState();
  mon.timeline.reset();
  mon.renderedLast = -1;
  mon.renderedCount = 0;
  mon.log.textContent = '';
  app.setMode('monitor');
  mon.onMessage({ type: 'snapshot', marking: {}, enabled: [], running: [], last_seq: 0, state: 'running' });
  const idle_fps = await frames(2000);
  const recs = runRecords(rate * seconds);
  let sent = 0;
  let n = 0;
  const t0 = performance.now();
  await new Promise((done) => {
    const tick = () => {
      n += 1;
      const t = performance.now() - t0;
      const due = Math.min(Math.floor((t / 1000) * rate), recs.length);
      if (due > sent) {
        mon.onMessage({ type: 'records', records: recs.slice(sent, due) });
        sent = due;
      }
      if (t >= seconds * 1000) return done();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  const fps = n / ((performance.now() - t0) / 1000);
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  const bars = document.querySelectorAll('[data-testid=run-timeline] rect.tl-bar').length;
  const want = recs.filter((r) => r.type === 'dispatched').length;
  mon.runId = null;
  return { records_per_s: rate, seconds, sent, fps, idle_fps, fps_ratio_to_idle: fps / idle_fps, bars_drawn: bars, bars_expected: want };
}"""
)


def main() -> int:
    from playwright.sync_api import sync_playwright

    handler = functools.partial(Quiet, directory=str(ROOT / "frontend"))
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{httpd.server_address[1]}/index.html"
    with_pos = json.dumps(philosophers_document(200, positions=True))
    out: dict[str, object] = {}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(url)
        page.wait_for_function("window.rtm !== undefined")
        page.wait_for_timeout(500)
        runs = [page.evaluate(OPEN_JS, with_pos) for _ in range(5)]
        net = json.loads(with_pos)["net"]
        expected = len(net["places"]) + len(net["transitions"]) + len(net["arcs"])
        assert all(r["drawn"] == expected for r in runs), (runs[0], expected)
        out["elements_drawn"] = expected
        out["open_render_ms_median"] = statistics.median(r["ms"] for r in runs)
        out["open_render_ms_all"] = [round(r["ms"], 1) for r in runs]
        # ELK on 1,000 nodes; its peer: the same net opened with positions.
        page.evaluate(OPEN_JS, json.dumps(philosophers_document(10, positions=False)))  # loads ELK
        small_with = json.dumps(philosophers_document(100, positions=True))
        small_without = json.dumps(philosophers_document(100, positions=False))
        peer = [page.evaluate(OPEN_JS, small_with) for _ in range(3)]
        runs = [page.evaluate(OPEN_JS, small_without) for _ in range(3)]
        out["layout_1000_nodes"] = {
            "elk_layout_ms_median": statistics.median(r["layout_ms"] for r in runs),
            "elk_layout_ms_all": [round(r["layout_ms"]) for r in runs],
            "open_layout_render_ms_median": statistics.median(r["ms"] for r in runs),
            "peer_open_render_with_positions_ms_median": statistics.median(r["ms"] for r in peer),
        }
        # Baseline: the same drag in a net of 5 philosophers (25 places), to
        # separate what the machine allows (frames under load) from what the
        # big net costs.
        page.evaluate(OPEN_JS, json.dumps(philosophers_document(20, positions=True)))
        out["drag_baseline_100_nodes"] = page.evaluate(DRAG_JS.replace("Eat_100", "Eat_10"), 3)
        page.evaluate(OPEN_JS, with_pos)
        out["drag"] = page.evaluate(DRAG_JS, 3)
        # The monitor's default view shows the whole net (fit: labels hidden by
        # the level of detail); at zoom 1 about a quarter of it shows, labelled.
        out["marking_updates_fit"] = page.evaluate(MARKING_JS, [200, 5, "fit"])
        page.evaluate(OPEN_JS, with_pos)
        out["marking_updates_zoom1"] = page.evaluate(MARKING_JS, [200, 5, "zoom1"])
        page.evaluate(OPEN_JS, with_pos)
        out["token_game"] = page.evaluate(TOKEN_JS, 100)
        page.evaluate(OPEN_JS, with_pos)
        out["token_game_trace"] = token_game_trace(page, 30)
        runs = [page.evaluate(TIMELINE_JS, 10_000) for _ in range(3)]
        out["timeline_10000_records_ms_median"] = statistics.median(r["ms"] for r in runs)
        out["timeline_10000_records_bars"] = runs[0]["bars"]
        peer = [page.evaluate(TIMELINE_JS, 1_000) for _ in range(3)]
        out["timeline_1000_records_ms_median"] = statistics.median(r["ms"] for r in peer)
        page.evaluate(OPEN_JS, json.dumps(philosophers_document(5, positions=True)))
        out["timeline_live"] = page.evaluate(LIVE_JS, [200, 5])
        browser.close()
    httpd.shutdown()
    out["load_average_1min"] = os.getloadavg()[0]
    out["cpus"] = os.cpu_count()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
