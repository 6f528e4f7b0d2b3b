"""``rtm serve`` prints the editor URL (with the demo net) once the service
answers, and the 3D scene URL once the scene answers, not before."""

from __future__ import annotations

import json
import signal
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from backend import launch
from backend.commands.serve_announce import announce


def _server(routes: dict[str, bytes]) -> ThreadingHTTPServer:
    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):
            body = routes.get(self.path)
            self.send_response(200 if body is not None else 404)
            self.end_headers()
            self.wfile.write(body or b"")

        def log_message(self, *args):
            pass

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv


def test_the_scene_url_is_printed_only_once_the_scene_answers():
    # A port for the scene that nothing listens on yet.
    scene = _server({"/": b"<html>viser</html>"})
    scene_port = scene.server_address[1]
    scene.shutdown()
    scene.server_close()
    health = json.dumps({"status": "ok", "viser_url": f"http://127.0.0.1:{scene_port}/"}).encode()
    svc = _server({"/api/health": health, "/api/nets/puma_pick_and_place": b"{}"})
    base = f"http://127.0.0.1:{svc.server_address[1]}/"
    lines: list[tuple[float, str]] = []
    t = threading.Thread(
        target=announce,
        args=(base,),
        kwargs={"out": lambda s: lines.append((time.monotonic(), s)), "wait_s": 30},
    )
    t.start()
    deadline = time.monotonic() + 10
    while not lines and time.monotonic() < deadline:
        time.sleep(0.05)
    assert [s for _, s in lines] == [f"rtm serve: editor {base}#net=puma_pick_and_place"]
    time.sleep(0.6)
    assert len(lines) == 1  # the scene does not answer yet: nothing more said
    started = time.monotonic()
    late = ThreadingHTTPServer(("127.0.0.1", scene_port), scene.RequestHandlerClass)
    threading.Thread(target=late.serve_forever, daemon=True).start()
    t.join(timeout=20)
    assert [s for _, s in lines][1] == f"rtm serve: 3D scene http://127.0.0.1:{scene_port}/"
    assert lines[1][0] >= started
    for srv in (late, svc):
        srv.shutdown()
        srv.server_close()


def test_rtm_serve_prints_the_editor_url_that_answers(tmp_path):
    argv = launch.rtm("serve", "--port", "0", "--data", str(tmp_path), "--no-robot")
    proc = launch.Launched(argv, name="rtm serve")
    try:
        last = proc.wait_line("3D scene", 60)
        seen = [line.strip() for line in proc.lines[: proc.lines.index(last) + 1]]
        editor = next((s for s in seen if s.startswith("rtm serve: editor ")), None)
        assert editor, seen
        url = editor.removeprefix("rtm serve: editor ")
        assert url.endswith("/#net=puma_pick_and_place")
        import urllib.request

        with urllib.request.urlopen(
            url.split("#")[0] + "api/nets/puma_pick_and_place", timeout=10
        ) as r:
            assert r.status == 200
        assert "rtm serve: no 3D scene (started with --no-robot)" in seen
        listening = next(s for s in seen if s.startswith("rtm serve: listening on "))
        assert seen.index(listening) < seen.index(editor)
    finally:
        code = proc.stop(timeout_s=15)
    assert code != -signal.SIGKILL, "rtm serve did not stop on SIGTERM"
