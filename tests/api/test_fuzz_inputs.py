"""Every input format, nested, huge and malformed, at the CLI and the API:
never a traceback, never a 5xx (docs/security.md, "Input bounds").

Each format starts from a valid example and hypothesis puts one bad thing
in it: nesting past any parser's recursion (JSON arrays and objects,
conditions' parentheses and ``not``, XML elements, TOML arrays and inline
tables), integers of thousands of digits (past int()'s 4,300), lone
surrogates, NUL bytes, invalid bytes, truncation. The CLI is driven in
process (``backend.cli.main``), so an escaping exception fails the test
with its traceback; the API through httpx on the ASGI app.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.api.app import create_app
from backend.cli import main as rtm_main
from backend.petri.errors import NetError
from backend.petri.io import load_net_text
from backend.petri.io.pnml import document_to_pnml
from backend.services import Services, Settings
from backend.services.processes import load_local
from backend.services.runs import RunOptions
from backend.taskserver.protocol import ProtocolError, encode, parse_message
from tests.api.test_ws_hub import _ws_call

ROOT = Path(__file__).resolve().parents[2]
STEPPED = (ROOT / "nets/examples/exec/stepped.json").read_text(encoding="utf-8")
LOCATIONS = (ROOT / "nets/examples/exec/locations.toml").read_text(encoding="utf-8")
TASKS = (ROOT / "nets/examples/exec/tasks_arm.toml").read_text(encoding="utf-8")
LOCAL = (ROOT / "nets/examples/local.toml").read_text(encoding="utf-8")
PNML = document_to_pnml(load_net_text(STEPPED))
FUZZ = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
MARK = "@@bad@@"

DEPTH = st.integers(65, 3000)
DIGITS = st.integers(19, 12_000)


@st.composite
def json_fragment(draw: st.DrawFn) -> str:
    """Raw JSON text of one bad value."""
    d = draw(DEPTH)
    kind = draw(
        st.sampled_from(
            ["array", "object", "int", "negint", "surrogate", "nul", "long", "cond", "not"]
        )
    )
    return {
        "array": lambda: "[" * d + "1" + "]" * d,
        "object": lambda: '{"a": ' * d + "1" + "}" * d,
        "int": lambda: "9" * draw(DIGITS),
        "negint": lambda: "-" + "1" * draw(DIGITS),
        "surrogate": lambda: draw(st.sampled_from(['"\\ud800"', '"a\\udfffb"', '"\\udc00x"'])),
        "nul": lambda: '"a\\u0000b"',
        "long": lambda: json.dumps("x" * draw(st.integers(10_000, 200_000))),
        "cond": lambda: json.dumps("(" * d + "e" + ")" * d),
        "not": lambda: json.dumps("not " * d + "e"),
    }[kind]()


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def bad_json(draw: st.DrawFn, seed: Any, extra_keys: tuple[str, ...] = ()) -> bytes:
    """``seed`` with one value (or a new key) replaced by a bad fragment, or
    the text truncated or spoiled by bytes."""
    how = draw(st.sampled_from(["replace", "replace", "replace", "key", "truncate", "bytes"]))
    text = json.dumps(seed)
    if how == "truncate":
        return text.encode()[: draw(st.integers(0, max(0, len(text) - 1)))]
    if how == "bytes":
        at = draw(st.integers(0, len(text)))
        junk = draw(st.sampled_from([b"\xff\xfe", b"\x00", b"\xed\xa0\x80", b"\x80", b"\\u"]))
        return text.encode()[:at] + junk + text.encode()[at:]
    value = json.loads(text)
    fragment = draw(json_fragment())
    if how == "key" or not isinstance(value, dict):
        key = draw(st.sampled_from([*extra_keys, "zz"])) if extra_keys else "zz"
        if isinstance(value, dict):
            value[key] = MARK
            return json.dumps(value).replace(json.dumps(MARK), fragment).encode()
        return fragment.encode()
    path = draw(st.sampled_from(_paths(value)[1:] or [()]))
    if not path:
        return fragment.encode()
    node = value
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = MARK
    return json.dumps(value).replace(json.dumps(MARK), fragment).encode()


@st.composite
def bad_pnml(draw: st.DrawFn) -> bytes:
    d = draw(DEPTH)
    how = draw(
        st.sampled_from(["marking", "nest", "truncate", "charref", "bytes", "priority", "payload"])
    )
    text = PNML
    if how == "marking":
        return text.replace("<text>1</text>", f"<text>{'7' * draw(DIGITS)}</text>", 1).encode()
    if how == "nest":
        return text.replace("</page>", "<x>" * d + "</x>" * d + "</page>", 1).encode()
    if how == "truncate":
        return text.encode()[: draw(st.integers(0, len(text) - 1))]
    if how == "charref":
        return text.replace('id="p0"', 'id="p&#xD800;0"', 1).encode()
    if how == "priority":
        return text.replace(
            "<place ", f"<priority>{'5' * draw(DIGITS)}</priority><place ", 1
        ).encode()
    if how == "payload":
        nested = "[" * d + "]" * d
        return text.replace(
            "</net>", f'<toolspecific tool="rtm" version="1">{nested}</toolspecific></net>', 1
        ).encode()
    at = draw(st.integers(0, len(text)))
    return (
        text.encode()[:at]
        + draw(st.sampled_from([b"\x00", b"\xff", b"\xed\xa0\x80"]))
        + text.encode()[at:]
    )


@st.composite
def bad_toml(draw: st.DrawFn, seed: str) -> bytes:
    """A TOML file that is bad for sure (never accidentally valid)."""
    d = draw(DEPTH)
    how = draw(st.sampled_from(["array", "inline", "int", "bytes", "cut", "key"]))
    head, _, rest = seed.partition("\n[")
    if how == "array":
        return (f"zz = {'[' * d}1{']' * d}\n" + seed).encode()
    if how == "inline":
        return (f"zz = {'{a = ' * d}1{'}' * d}\n" + seed).encode()
    if how == "int":
        return (f"zz = {'3' * draw(DIGITS)}\n" + seed).encode()
    if how == "bytes":
        junk = draw(st.sampled_from([b"\xff\xfe", b"\xed\xa0\x80", b"\x00"]))
        return seed.encode() + b'\nzz = "' + junk + b'"\n'
    if how == "key":
        return (seed + "\n" + "a." * d + "b = 1\nzz = [\n").encode()
    return (head + "\n[" + rest[: draw(st.integers(0, len(rest)))] + "\n= [").encode()


class Api:
    """One app and one event loop for the module's API probes."""

    def __init__(self, tmp: Path) -> None:
        self.services = Services.open(Settings(data=tmp / "data", local_processes=None))
        self.app = create_app(services=self.services)
        self.loop = asyncio.Runner()
        self.client = httpx.AsyncClient(
            transport=httpx.ASGITransport(app=self.app), base_url="http://127.0.0.1"
        )
        self.net = self.services.nets.create(json.loads(STEPPED)).id
        self.run = self.services.runs.create(self.net, RunOptions(backend="simulated")).id

    def post(self, url: str, content: bytes, ctype: str = "application/json") -> httpx.Response:
        r = self.loop.run(self.client.post(url, content=content, headers={"content-type": ctype}))
        assert r.status_code < 500, f"{url} -> {r.status_code}: {r.text[:300]}"
        if r.status_code >= 400:
            assert set(r.json()["error"]) >= {"code", "message"}, r.text[:300]
        return r

    def close(self) -> None:
        self.loop.run(self.services.runs.shutdown())
        self.loop.run(self.client.aclose())
        self.loop.close()
        self.services.close()


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Api]:
    a = Api(tmp_path_factory.mktemp("fuzz-inputs"))
    try:
        yield a
    finally:
        a.close()


def cli(*argv: str) -> tuple[int, str]:
    """``rtm ARGV`` in process: the exit code and stderr; an exception that
    escapes main() fails the test with its traceback."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = rtm_main(list(argv))
        except SystemExit as exit_:  # argparse's own refusals
            code = int(exit_.code or 0)
    assert "Traceback" not in err.getvalue(), err.getvalue()[-2000:]
    return code, err.getvalue()


# -- net documents (JSON) and their conditions ------------------------------------------


@FUZZ
@given(bad_json(json.loads(STEPPED)))
def test_net_json_at_the_api(api: Api, body: bytes) -> None:
    api.post("/api/nets", body)
    api.post("/api/validate", body)
    api.post("/api/nets/import", body)


@FUZZ
@given(bad_json(json.loads(STEPPED)))
def test_net_json_at_the_cli(tmp_path: Path, body: bytes) -> None:
    path = tmp_path / "net.json"
    path.write_bytes(body)
    code, _ = cli("analyze", str(path), "--max-states", "50")
    assert code in (0, 2, 3)


@FUZZ
@given(json_fragment())
def test_conditions_at_the_api_and_the_cli(api: Api, tmp_path: Path, fragment: str) -> None:
    api.post("/api/validate/condition", b'{"condition": ' + fragment.encode() + b"}")
    doc = json.loads(STEPPED)
    doc["interpretation"]["conditions"] = {"t0": MARK}
    text = json.dumps(doc).replace(json.dumps(MARK), fragment)
    api.post("/api/nets", text.encode())
    path = tmp_path / "cond.json"
    path.write_text(text, encoding="utf-8")
    assert cli("analyze", str(path))[0] in (0, 2, 3)


def test_the_reported_crashes_are_refusals_naming_the_element(api: Api, tmp_path: Path) -> None:
    """The findings as they were reported, each now a 4xx / exit 2 that says what."""
    nested = "(" * 500 + "e" + ")" * 500
    doc = json.loads(STEPPED)
    doc["interpretation"]["conditions"] = {"t0": nested}
    for url in ("/api/nets", "/api/nets/import", "/api/validate"):
        r = api.post(url, json.dumps(doc).encode())
        body = r.json()
        error = body.get("error") or {}
        assert "nested more than 64" in json.dumps(error), (url, body)
    r = api.post("/api/validate/condition", json.dumps({"condition": nested}).encode())
    assert r.status_code == 200 and "nested more than 64" in r.text
    deep = "[" * 1000 + "]" * 1000
    r = api.post("/api/nets/import", deep.encode())
    assert r.status_code == 422 and "nested more than 64" in r.json()["error"]["message"]
    huge = PNML.replace("<text>1</text>", f"<text>{'7' * 100_000}</text>", 1)
    r = api.post("/api/nets/import", huge.encode(), "application/xml")
    assert r.status_code == 422 and "100000 digits" in r.json()["error"]["message"]
    surrogate = STEPPED.replace('"step-by-step execution"', '"\\ud800"')
    r = api.post("/api/nets", surrogate.encode())
    assert r.status_code == 422 and "surrogate" in r.json()["error"]["message"]
    path = tmp_path / "nested.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    code, err = cli("analyze", str(path))
    assert code == 2 and "transition t0" in err and "nested more than 64" in err
    pnml = tmp_path / "huge.pnml"
    pnml.write_text(huge, encoding="utf-8")
    code, err = cli("analyze", str(pnml))
    assert code == 2 and "initial marking" in err


# -- PNML ------------------------------------------------------------------------------


@FUZZ
@given(bad_pnml())
def test_pnml_at_the_api_and_the_cli(api: Api, tmp_path: Path, body: bytes) -> None:
    api.post("/api/nets/import", body, "application/xml")
    path = tmp_path / "net.pnml"
    path.write_bytes(body)
    assert cli("analyze", str(path))[0] in (0, 2, 3)


# -- TOML files: locations, task descriptions, local processes ---------------------------


@FUZZ
@given(bad_toml(LOCATIONS))
def test_location_files_at_the_cli(tmp_path: Path, text: bytes) -> None:
    path = tmp_path / "loc.toml"
    path.write_bytes(text)
    code, err = cli("run", str(ROOT / "nets/examples/exec/stepped.json"), "--locations", str(path))
    assert code == 2 and str(path) in err


@FUZZ
@given(bad_toml(TASKS))
def test_task_descriptions_at_the_cli(tmp_path: Path, text: bytes) -> None:
    path = tmp_path / "tasks.toml"
    path.write_bytes(text)
    code, err = cli("task-server", "--config", str(path), "--port", "70000")
    assert code == 2 and str(path) in err


@FUZZ
@given(bad_toml(LOCAL))
def test_local_process_files(tmp_path: Path, text: bytes) -> None:
    path = tmp_path / "local.toml"
    path.write_bytes(text)
    with pytest.raises(NetError):
        load_local(path)
    # rtm serve checks the file before it binds; a bad port makes sure it never does
    code, _ = cli("serve", "--local", str(path), "--data", str(tmp_path / "d"), "--port", "70000")
    assert code == 2


# -- run options and analysis parameters -------------------------------------------------


@FUZZ
@given(
    bad_json({"net_id": "mutex", "backend": "simulated", "seed": 1, "max_firings": 10}),
    bad_json({"max_states": 100}, ("max_states", "tol", "horizon_s", "runs", "seed")),
    st.sampled_from(["qualitative", "coverability", "gspn", "reliability", "cost", "language"]),
)
def test_run_options_and_analysis_parameters_at_the_api(
    api: Api, options: bytes, params: bytes, kind: str
) -> None:
    api.post("/api/runs", options)
    api.post(f"/api/nets/{api.net}/analysis/{kind}", params)
    api.post(f"/api/runs/{api.run}/tokens", options)


NUMBERS = st.one_of(
    st.integers(19, 6000).map(lambda n: "9" * n),
    st.sampled_from(["nan", "inf", "-1", "1e999", "0x10", "\x00", "1" + "\x00", "", "--"]),
)


@FUZZ
@given(NUMBERS, NUMBERS)
def test_run_options_and_analysis_parameters_at_the_cli(tmp_path: Path, a: str, b: str) -> None:
    net = str(ROOT / "nets/examples/exec/stepped.json")
    assert cli("analyze", net, "--max-states", a)[0] in (0, 2, 3)
    loc = str(ROOT / "nets/examples/exec/locations.toml")
    assert cli("run", net, "--locations", loc, "--max-firings", a, "--timeout", b)[0] == 2
    assert cli("gspn", net, "--tol", b)[0] in (0, 2, 3)


# -- websocket messages and task-server protocol frames ----------------------------------


@FUZZ
@given(st.one_of(json_fragment(), st.text(max_size=50)), st.sampled_from(["after", "batch"]))
def test_websocket_messages_and_queries(api: Api, fragment: str, key: str) -> None:
    from urllib.parse import quote

    async def probe() -> list[dict[str, Any]]:
        return await _ws_call(api.app, f"/ws/runs/{api.run}", f"{key}={quote(fragment)}")

    sent = api.loop.run(probe())
    assert sent, "the app answered nothing"
    assert sent[0]["type"] in ("websocket.accept", "websocket.close")

    async def talk() -> list[dict[str, Any]]:
        # a client's frames are read and ignored; a bad one must not break the stream
        return await _ws_call(api.app, f"/ws/runs/{api.run}", frames=[fragment, fragment[:7]])

    sent = api.loop.run(talk())
    assert sent[0]["type"] == "websocket.accept"


HELLO = {"type": "hello", "version": 1, "token": "t" * 32, "client": "fuzz"}


@FUZZ
@given(bad_json(HELLO, ("type", "id", "parameters")))
def test_task_server_protocol_frames(frame: bytes) -> None:
    for variant in (frame, frame.decode("utf-8", "replace")):
        try:
            msg = parse_message(variant)
        except ProtocolError as err:
            assert str(err), "a refusal names what is wrong"
        else:  # accepted: a protocol message that survives its own encoding
            assert parse_message(encode(msg)) == msg


def test_the_store_refuses_a_lone_surrogate_naming_it(tmp_path: Path) -> None:
    """Behind the API's bounds, the store itself: a name SQLite cannot encode
    is a NetError (a 4xx), not the driver's UnicodeEncodeError (a 500)."""
    from backend.store.db import Store

    store = Store(tmp_path / "s.sqlite3")
    try:
        with pytest.raises(NetError, match="name: a lone surrogate U\\+D800"):
            store.create_net({"name": "a\ud800"})
        rec = store.create_net({"name": "fine"})
        with pytest.raises(NetError, match="name: a lone surrogate U\\+DFFF"):
            store.update_net(rec.id, 1, {"name": "\udfff"})
        assert store.get_net(rec.id).revision == 1
    finally:
        store.close()


LEARNING_STATE = {"format": "rtm-learning-state", "version": 1, "tasks": {}}


@FUZZ
@given(bad_json(LEARNING_STATE, ("tasks", "format")), json_fragment())
def test_learning_state_files_and_final_markings_at_the_cli(
    tmp_path: Path, state: bytes, marking: str
) -> None:
    """The JSON files and arguments of rtm evaluate, learn, run and
    conformance go through the same bounds as net documents."""
    fig1 = str(ROOT / "nets/examples/fig1a.json")
    path = tmp_path / "state.json"
    path.write_bytes(state)
    assert cli("evaluate", fig1, "--policy", "learned", "--state", str(path))[0] in (0, 2, 3)
    log = tmp_path / "log.xes"
    log.write_text("<log/>", encoding="utf-8")
    assert cli("conformance", fig1, str(log), "--final-marking", marking)[0] in (0, 2, 3)
