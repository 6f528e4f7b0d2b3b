"""What the tests share, so that each module says only what it checks.

Tests import these helpers (``from tests.conftest import net_doc,
rtm_serve``); they come in sections:

* paths and reference nets: ``ROOT``, ``EXAMPLES``, ``example_doc``,
  ``reference`` (the nets written by others stay in ``../shared/reference``;
  a missing one fails its test with the path, never skips it), the MCC net
  lists, ``mcc_net`` and ``reachability_bfs`` (the reference firing rule as
  a second method);
* processes: ``rtm_serve``, ``local_serve``, ``puma_serve``, ``puma_driver``,
  ``puma_stack``, ``start_task_server``, ``zenoh_router``, all started by
  :mod:`backend.launch` (argv lists, a deadline on every wait, the group
  killed at the end), which bench/ and examples/ use too; ``pid_alive`` and
  ``processes_with_env`` to see what is left;
* the command line: ``run_python``, ``rtm_cli``, ``cli_main``, ``run_example``,
  ``run_node_module``; task-server configuration files (``write_config``);
* the API: ``app_client`` in this process; ``post_net``, ``post_run`` and the
  bounded waits ``await_run``, ``await_view``, ``await_records``,
  ``await_until`` (``wait_run``, ``wait_until`` for services in a subprocess);
* net documents: ``net_doc`` and ``task`` (documents), ``make_net`` (a
  :class:`PetriNet`).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import os
import subprocess
import sys
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import httpx
import pytest

from backend import launch
from backend.launch import free_port, socket_path, wait_until
from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "nets" / "examples"
REFERENCE = (ROOT.parent / "shared" / "reference").resolve()

T = TypeVar("T")


def example_doc(path: str) -> dict[str, Any]:
    """A net document of nets/examples (``path`` below it, e.g. ``exec/stepped.json``)."""
    return json.loads((EXAMPLES / path).read_text(encoding="utf-8"))


def reference(*parts: str) -> Path:
    """A file or folder of ../shared/reference; fails (never skips) when missing."""
    path = REFERENCE.joinpath(*parts)
    if not path.exists():
        pytest.fail(
            f"reference net missing: {path} (the folder ../shared/reference next to the repository)"
        )
    return path


MCC_SMALL = [
    "BridgeAndVehicles-PT-V04P05N02",
    "CircadianClock-PT-000001",
    "CircularTrains-PT-012",
    "DatabaseWithMutex-PT-02",
    "DoubleExponent-PT-001",
    "DrinkVendingMachine-PT-02",
    "ERK-PT-000001",
    "Eratosthenes-PT-010",
    "FMS-PT-00002",
    "HouseConstruction-PT-00002",
    "LamportFastMutEx-PT-2",
    "NeoElection-PT-2",
    "Philosophers-PT-000005",
    "Railroad-PT-005",
    "ResAllocation-PT-R003C002",
    "RobotManipulation-PT-00001",
    "SharedMemory-PT-000005",
    "ShieldRVt-PT-001A",
    "SimpleLoadBal-PT-02",
    "Sudoku-PT-AN02",
    "TokenRing-PT-005",
]
"""Nets of the Model Checking Contest folder whose state spaces are small
enough to explore in full in a test."""

SMALL_BOUNDED_MCC = [
    n
    for n in MCC_SMALL
    if n
    not in {
        "BridgeAndVehicles-PT-V04P05N02",
        "DrinkVendingMachine-PT-02",
        "FMS-PT-00002",
        "HouseConstruction-PT-00002",
        "Railroad-PT-005",
        "SharedMemory-PT-000005",
        "SimpleLoadBal-PT-02",
    }
]
"""Those of :data:`MCC_SMALL` whose coverability trees stay small too."""


def reachability_bfs(net: PetriNet) -> tuple[set[Any], int]:
    """Reachable markings and the number of (marking, enabled transition)
    edges, by breadth-first search with the reference firing rule
    (backend.petri.semantics): the second method the analyses are checked
    against."""
    from backend.petri.marking import Marking
    from backend.petri.semantics import enabled_transitions, fire

    m0 = Marking(net.initial_marking())
    seen, edges, queue = {m0}, 0, collections.deque([m0])
    while queue:
        m = queue.popleft()
        for t in enabled_transitions(net, m):
            edges += 1
            m2 = fire(net, m, t)
            if m2 not in seen:
                seen.add(m2)
                queue.append(m2)
    return seen, edges


def mcc_net(name: str) -> PetriNet:
    """A net of the Model Checking Contest folder, read with rtm's PNML loader."""
    from backend.petri.io import load_net_file

    return load_net_file(reference("mcc", f"{name}.pnml")).net


def rtm_serve(
    data: Path,
    *args: str,
    env: Mapping[str, str] | None = None,
    timeout_s: float = 90.0,
) -> launch.Service:
    """``rtm serve --port FREE --data DATA ARGS``, answering; its output goes
    to ``serve-PORT.log`` beside the data directory. Use it as a context
    manager (the clean stop of :class:`backend.launch.Launched`)."""
    port = free_port()
    log = Path(data).parent / f"serve-{port}.log"
    return launch.serve(data, port=port, args=args, env=env, log=log, timeout_s=timeout_s)


def _exec_task_server(name: str) -> str:
    """A ``[[process]]`` entry of a local process file: the exec example's
    task server ``name`` on a port ``rtm serve`` picks (``{port}``)."""
    config = f"{{root}}/nets/examples/exec/tasks_{name}.toml"
    argv = f'["{{python}}", "-m", "backend.cli", "task-server", "--config", "{config}", "--port", "{{port}}"]'
    return f"""
[[process]]
name = "{name}"
kind = "task_server"
argv = {argv}
ready = "listening on"
server = {{ url = "ws://127.0.0.1:{{port}}", token = "change-me-{name}-token" }}
"""


EXEC_LOCAL = (
    _exec_task_server("arm")
    + _exec_task_server("vision")
    + """
[actions]
grasp_object = "arm"
go_home = "arm"
locate_blob = "vision"
"""
)
"""A local process file: the arm and vision task servers of nets/examples/exec
on ports ``rtm serve`` picks, and which actions each one runs."""


def local_serve(
    tmp: Path, local: str, *args: str, env: Mapping[str, str] | None = None
) -> launch.Service:
    """``rtm serve --no-robot --local TMP/local.toml ARGS`` on ``TMP/data``,
    the local process file written from ``local`` (TOML text; "" for none)."""
    path = tmp / "local.toml"
    path.write_text(local, encoding="utf-8")
    return rtm_serve(tmp / "data", "--no-robot", "--local", str(path), *args, env=env)


def looping_pick_place(cycles: int) -> dict[str, Any]:
    """pick_place.json with the success branch back to the start: each cycle
    runs locate_blob (vision) and grasp_object (arm) on the real task servers."""
    doc = json.loads((EXAMPLES / "exec" / "pick_place.json").read_text(encoding="utf-8"))
    for arc in doc["net"]["arcs"]:
        if arc == {"source": "t_grasped", "target": "done"}:
            arc["target"] = "ready"
    doc["interpretation"].pop("goal_marking")
    doc["name"] = f"pick and place, {cycles} cycles"
    return doc


def puma_serve(data: Path, *args: str, env: Mapping[str, str] | None = None) -> launch.Service:
    """``rtm serve`` with its default local process file: the simulated Puma
    driver (its 3D scene on a free port of its own) and the Puma task server."""
    env = {**os.environ, "RTM_VISER_PORT": str(free_port()), **(env or {})}
    return rtm_serve(data, *args, env=env, timeout_s=120.0)


@contextlib.contextmanager
def puma_driver(
    *args: str, socket_file: str | None = None, timeout_s: float = 90.0, **options: Any
) -> Iterator[launch.PumaDriver]:
    """The simulated Puma driver (:func:`backend.launch.puma_driver`, whose
    ``seed``, ``realtime_factor``, ``viewer`` and ``env`` ``options`` are)
    for a block; afterwards the test fails unless SIGTERM ended it with
    exit 0 and it removed its socket (the driver's documented stop)."""
    drv = launch.puma_driver(socket_file, args=args, timeout_s=timeout_s, **options)
    try:
        yield drv
    finally:
        code = drv.stop()
    assert code == 0, drv.fail("did not stop with exit 0 on SIGTERM")
    assert not os.path.exists(drv.socket), f"the driver left its socket {drv.socket}"


@contextlib.contextmanager
def zenoh_router() -> Iterator[tuple[Any, str]]:
    """A Zenoh router session in this process on a free loopback port (no
    multicast scouting); yields the session and its locator."""
    import zenoh

    locator = f"tcp/127.0.0.1:{free_port()}"
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps([locator]))
    session = zenoh.open(config)
    try:
        yield session, locator
    finally:
        session.close()


PUMA_TOKEN = "puma-e2e-token-0123456789"
PUMA_NET = EXAMPLES / "puma_pick_and_place.json"
PUMA_TASKS = EXAMPLES / "puma" / "tasks.toml"


@contextlib.contextmanager
def puma_stack(tmp: Path, *driver_args: str) -> Iterator[tuple[str, Path]]:
    """The demo's deployment minus the browser and ``rtm serve``: the unpaced
    driver (seed 1 unless ``driver_args`` say otherwise) and ``rtm
    task-server --config nets/examples/puma/tasks.toml``; yields the driver's
    socket and a location file naming the task server."""
    sock = socket_path()
    env = {**os.environ, "RTM_PUMA_SOCKET": sock, "RTM_TASK_SERVER_TOKEN": PUMA_TOKEN}
    with (
        puma_driver(*driver_args, socket_file=sock, env=env),
        launch.task_server(PUMA_TASKS, env=env) as ts,
    ):
        loc = tmp / "locations.toml"
        loc.write_text(
            f'[servers.puma]\nurl = "{ts.url}"\ntoken_env = "RTM_TASK_SERVER_TOKEN"\n',
            encoding="utf-8",
        )
        yield sock, loc


def rtm_run_puma(loc: Path, *extra: str) -> tuple[int, list[dict[str, Any]], str]:
    """``rtm run nets/examples/puma_pick_and_place.json --locations LOC --json
    EXTRA`` (a :func:`puma_stack`'s location file): exit code, records, stderr."""
    out = subprocess.run(
        [*launch.rtm("run", str(PUMA_NET), "--locations", str(loc), "--json"), *extra],
        cwd=ROOT,
        env={**os.environ, "RTM_TASK_SERVER_TOKEN": PUMA_TOKEN},
        capture_output=True,
        text=True,
        timeout=600,
    )
    recs = [json.loads(x) for x in out.stdout.splitlines() if x.startswith("{")]
    return out.returncode, recs, out.stderr


def processes_with_env(name: str, value: str) -> dict[int, int]:
    """Live (non-zombie) processes whose environment holds ``name=value``:
    pid -> start time (clock ticks since boot). Found from /proc, independently
    of the code that started them."""
    needle = f"{name}={value}".encode()
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as fh:
                env = fh.read().split(b"\0")
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        if needle in env and fields[0] != b"Z":
            found[int(entry)] = int(fields[19])
    return found


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (dead for our purpose)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        # gone between kill(0) and the read: the open fails with ENOENT, or
        # succeeds and the read of a reaped task fails with ESRCH
        return False


def make_net(
    m0: dict[str, int],
    transitions: dict[str, tuple[dict[str, int], dict[str, int]]],
    capacity: dict[str, int] | None = None,
    inhibitors: dict[str, dict[str, int]] | None = None,
) -> PetriNet:
    """A net from ``{t: (inputs, outputs)}`` with arc weights; places in the
    order of ``m0`` (their initial marking), optional capacities and
    inhibitor arcs ``{t: {place: weight}}``."""
    capacity = capacity or {}
    arcs = []
    for t, (ins, outs) in transitions.items():
        arcs += [Arc(source=p, target=t, weight=w) for p, w in ins.items()]
        arcs += [Arc(source=t, target=p, weight=w) for p, w in outs.items()]
    for t, inh in (inhibitors or {}).items():
        arcs += [Arc(source=p, target=t, weight=w, kind=ArcKind.INHIBITOR) for p, w in inh.items()]
    return PetriNet(
        places=[Place(id=p, initial_tokens=n, capacity=capacity.get(p)) for p, n in m0.items()],
        transitions=[Transition(id=t) for t in transitions],
        arcs=arcs,
    )


# --- the command line


def run_python(
    *args: str, timeout: float = 120, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """``python ARGS`` (this interpreter) in the repository, text output
    captured, never a shell; ``env`` adds to (or overrides) this environment."""
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def rtm_cli(
    *args: str, timeout: float = 120, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """``rtm ARGS`` as a process (:func:`run_python` of ``-m backend.cli``)."""
    return run_python("-m", "backend.cli", *args, timeout=timeout, env=env)


def run_example(
    script: str, *args: str, url: str, timeout: float = 60
) -> subprocess.CompletedProcess[str]:
    """``python examples/SCRIPT ARGS`` against the service at ``url`` (``RTM_URL``)."""
    path = str(ROOT / "examples" / script)
    return run_python(path, *args, env={"RTM_URL": url}, timeout=timeout)


def run_node_module(script: str, payload: Any, timeout: float = 120) -> Any:
    """The JSON that the ES module ``script`` prints for ``payload`` (JSON on
    its stdin), run by node (>= 20, as the frontend's core needs); a missing
    node fails the test."""
    import shutil

    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed (the frontend core needs node >= 20)")
    proc = subprocess.run(
        [node, "--input-type=module", "-e", script],
        input=json.dumps(payload),
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
        check=True,
    )
    return json.loads(proc.stdout)


def cli_main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``rtm ARGS`` through its entry point in this process (for the many
    bad-input cases): exit code, stdout, stderr."""
    from backend.cli import main

    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# --- task servers: their configuration files and processes

TASK_TOKEN = "test-token-0123456789"
"""The token of the task servers the tests write configurations for."""


def toml_value(v: Any) -> str:
    """``v`` as a TOML value (strings escaped, lists and inline tables nested)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(v)


def write_config(
    path: Path,
    name: str,
    actions: list[dict[str, Any]] | str,
    *,
    token: str | None = TASK_TOKEN,
    heartbeat_s: float = 0.2,
    missed: int = 5,
) -> Path:
    """A task server's configuration file: ``[server]`` (name, token,
    heartbeat) and its ``[[action]]`` tables, given as dicts or as TOML text."""
    lines = ["[server]", f"name = {toml_value(name)}"]
    if token is not None:
        lines.append(f"token = {toml_value(token)}")
    lines += [f"heartbeat_s = {heartbeat_s}", f"dead_after_missed = {missed}", ""]
    if isinstance(actions, str):
        lines.append(actions)
    for action in actions if isinstance(actions, list) else []:
        lines.append("[[action]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in action.items()]
        lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def start_task_server(
    tmp: Path, name: str, actions: list[dict[str, Any]] | str, **config: Any
) -> launch.TaskServer:
    """``rtm task-server`` on a port the kernel picks, with the configuration
    :func:`write_config` writes to ``TMP/NAME.toml``; stop it (or use it as
    a context manager)."""
    cfg = write_config(tmp / f"{name}.toml", name, actions, **config)
    return launch.task_server(cfg, log=tmp / f"{name}.log", timeout_s=30)


# --- the API in this process


@contextlib.asynccontextmanager
async def app_client(data: Path, **settings: Any) -> AsyncIterator[tuple[httpx.AsyncClient, Any]]:
    """The app on fresh Services (``Settings(data=DATA, local_processes=None,
    **settings)``) and an httpx client that drives it in this process;
    yields the client and the app, closes both (for settings the
    ``client`` fixture of tests/api does not take)."""
    from backend.api.app import create_app
    from backend.services import Services, Settings

    services = Services.open(Settings(data=data, local_processes=None, **settings))
    try:
        app = create_app(services=services)
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1") as c:
            yield c, app
    finally:
        services.close()


# --- waiting on the service: a run's view and records over HTTP, each with a deadline

Until = set[str] | Callable[[dict[str, Any]], bool]
"""A run is there once its state is one of these, or once this predicate of its view holds."""


def _holds(until: Until, view: dict[str, Any]) -> bool:
    return view["state"] in until if isinstance(until, set) else bool(until(view))


async def await_until(
    probe: Callable[[], Awaitable[T | None]],
    timeout_s: float = 20.0,
    what: str | Callable[[], str] = "the condition",
    *,
    interval_s: float = 0.02,
) -> T:
    """The first truthy value of ``await probe()``, tried every ``interval_s``;
    the test fails after ``timeout_s`` naming ``what`` (a callable is asked
    then, so the message can show the last state seen)."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        value = await probe()
        if value:
            return value
        if asyncio.get_running_loop().time() >= deadline:
            pytest.fail(
                f"after {timeout_s:g} s still waiting for {what() if callable(what) else what}"
            )
        await asyncio.sleep(interval_s)


async def post_net(c: httpx.AsyncClient, doc: dict[str, Any]) -> str:
    """The id of the net ``doc`` once ``POST /api/nets`` stored it (201)."""
    r = await c.post("/api/nets", json=doc)
    assert r.status_code == 201, r.text
    return r.json()["id"]


async def post_run(
    c: httpx.AsyncClient, net: dict[str, Any] | str, *, start: bool = False, **options: Any
) -> str:
    """The id of a new run of ``net`` (a document, posted first, or a stored
    net's id), on the simulated backend unless ``options`` say otherwise;
    started when ``start``."""
    if isinstance(net, dict):
        net = await post_net(c, net)
    r = await c.post("/api/runs", json={"net_id": net, "backend": "simulated", **options})
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    if start:
        r = await c.post(f"/api/runs/{run_id}/start")
        assert r.status_code == 200, r.text
    return run_id


async def await_view(
    c: httpx.AsyncClient, path: str, until: Until, timeout_s: float = 10.0
) -> dict[str, Any]:
    """The JSON of ``GET path`` (a run, a series: a view with a ``state``)
    once ``until`` holds."""
    last: dict[str, Any] = {}

    async def probe() -> dict[str, Any] | None:
        last.clear()
        last.update((await c.get(path)).json())
        return dict(last) if _holds(until, last) else None

    return await await_until(
        probe, timeout_s, lambda: f"{path} ({until}); it stays {last}", interval_s=0.01
    )


async def await_run(
    c: httpx.AsyncClient, run_id: str, until: Until, timeout_s: float = 10.0
) -> dict[str, Any]:
    """The run's view (``GET /api/runs/{id}``) once ``until`` holds."""
    return await await_view(c, f"/api/runs/{run_id}", until, timeout_s)


async def await_records(
    c: httpx.AsyncClient,
    run_id: str,
    until: Callable[[list[dict[str, Any]]], bool],
    timeout_s: float = 10.0,
) -> list[dict[str, Any]]:
    """The run's records (the first page, as ``GET /api/runs/{id}/records``
    gives them) once ``until(records)`` holds."""
    last: list[dict[str, Any]] = []

    async def probe() -> list[dict[str, Any]] | None:
        last[:] = (await c.get(f"/api/runs/{run_id}/records")).json()
        return list(last) if until(last) else None

    return await await_until(
        probe, timeout_s, lambda: f"records of run {run_id}; last: {last[-3:]}", interval_s=0.01
    )


def wait_run(
    c: httpx.Client, run_id: str, until: Until, timeout_s: float = 120.0
) -> dict[str, Any]:
    """:func:`await_run` for a synchronous client (a service in a subprocess)."""
    last: dict[str, Any] = {}

    def probe() -> dict[str, Any] | None:
        last.clear()
        last.update(c.get(f"/api/runs/{run_id}").json())
        return dict(last) if _holds(until, last) else None

    try:
        return wait_until(probe, timeout_s, f"run {run_id} ({until})", interval_s=0.1)
    except launch.LaunchError as err:
        pytest.fail(f"{err}; it stays {last.get('state')}")


# --- net documents (the JSON the API and the CLI read), written compactly


def task(
    place: str,
    *actions: tuple[Any, ...] | dict[str, Any],
    ok: Sequence[str] = (),
    fail: Sequence[str] = (),
    error: Sequence[str] = (),
    **extra: Any,
) -> dict[str, Any]:
    """A primitive task of an interpretation: its place, its alternative
    actions (``(name, reliability, cost)`` tuples, shorter ones leave the rest
    out, or dicts), and its success, failure and error transitions (paper
    III.A, the action alternatives of a primitive task)."""
    keys = ("name", "reliability", "cost")
    listed = [a if isinstance(a, dict) else dict(zip(keys, a, strict=False)) for a in actions]
    out: dict[str, Any] = {"place": place, "actions": listed}
    for key, ids in (("success", ok), ("failure", fail), ("error", error)):
        if ids:
            out[f"{key}_transitions"] = list(ids)
    return out | extra


def net_doc(
    arcs: str,
    *,
    name: str | None = "net",
    marking: Mapping[str, int] | None = None,
    roles: Mapping[str, str | None] | None = None,
    tasks: Sequence[dict[str, Any]] = (),
    places: str | None = None,
    transitions: str | None = None,
    names: Mapping[str, str] | None = None,
    inhibitors: str = "",
    at: str | Mapping[str, tuple[float, float]] | None = None,
    interpretation: Mapping[str, Any] | None = None,
    as_file: bool = False,
    **top: Any,
) -> dict[str, Any]:
    """A net document from paths of arcs, e.g. ``"idle>go>grip>ok>held grip>ko>idle"``.

    Each space-separated path alternates place, transition, place, ... from a
    place (``a>t`` is one arc); an arc met twice is written once, and a
    weight is ``*w`` after the target (``a>t*2``). Places and transitions
    come in the order of first appearance unless ``places`` / ``transitions``
    list them (space-separated); when ``transitions`` are listed, they alone
    are transitions, so a path may also start from one (``ta>a``).

    ``inhibitors`` are ``place>transition`` inhibitor arcs (after the
    others); ``names`` gives nodes their display names; ``marking`` is the
    initial marking; the places of ``tasks`` get the role ``primitive_task``
    and ``roles`` sets others (None: no role); ``at`` gives layout positions
    (or a string ``"node x y, ..."``); ``interpretation`` adds keys such as
    ``goal_marking`` next to the tasks; ``name`` None leaves the name out;
    ``as_file`` adds the header of a saved file (``format``, ``version``);
    ``top`` adds top-level keys (``timing``, ...).
    """
    found_p: list[str] = []
    found_t: list[str] = []
    arc_list: list[dict[str, Any]] = []
    seen: set[tuple[str, str]] = set()
    named_t = set(transitions.split()) if transitions else None
    for path in arcs.split():
        nodes = path.split(">")
        for k, node in enumerate(nodes):
            plain = node.split("*")[0]
            is_t = plain in named_t if named_t is not None else k % 2 == 1
            (found_t if is_t else found_p).append(plain)
            if k == 0:
                continue
            source, target = nodes[k - 1].split("*")[0], plain
            if (source, target) in seen:
                continue
            seen.add((source, target))
            arc: dict[str, Any] = {"source": source, "target": target}
            if "*" in node:
                arc["weight"] = int(node.split("*")[1])
            arc_list.append(arc)
    for pair in inhibitors.split():
        source, target = pair.split(">")
        arc_list.append({"source": source, "target": target, "kind": "inhibitor"})
    order_p = places.split() if places else list(dict.fromkeys(found_p))
    order_t = transitions.split() if transitions else list(dict.fromkeys(found_t))
    assert set(order_p) == set(found_p) and set(order_t) == set(found_t), (order_p, order_t)
    role_of: dict[str, str | None] = {t["place"]: "primitive_task" for t in tasks}
    role_of.update(roles or {})
    named = names or {}
    place_list = []
    for p in order_p:
        entry: dict[str, Any] = {"id": p, **({"name": named[p]} if p in named else {})}
        if (marking or {}).get(p):
            entry["initial_tokens"] = marking[p]
        if role_of.get(p):
            entry["role"] = role_of[p]
        place_list.append(entry)
    header = {"format": "rtm-net", "version": 1} if as_file else {}
    doc: dict[str, Any] = {**header, **({} if name is None else {"name": name}), **top}
    doc["net"] = {
        "places": place_list,
        "transitions": [{"id": t, **({"name": named[t]} if t in named else {})} for t in order_t],
        "arcs": arc_list,
    }
    interp = {**({"primitive_tasks": list(tasks)} if tasks else {}), **(interpretation or {})}
    if interp:
        doc["interpretation"] = interp
    if isinstance(at, str):  # "node x y, node x y, ..."
        at = {n: (json.loads(x), json.loads(y)) for n, x, y in (e.split() for e in at.split(","))}
    if at:
        doc["layout"] = {"nodes": {n: {"x": x, "y": y} for n, (x, y) in at.items()}}
    return doc
