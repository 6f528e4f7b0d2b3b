"""``rtm serve --ros2-domain D --zenoh-connect LOCATOR`` publishes each run's
records and the marking after each firing as ROS 2 topics in rmw_zenoh's
format. The subscriber here is written from rmw_zenoh's design document,
not from rtm's code: the key is spelled out literally, the CDR string and
the attachment are unpacked by hand."""

from __future__ import annotations

import asyncio
import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from backend.petri.errors import NetError
from backend.services import load_settings
from tests.conftest import await_run, example_doc, rtm_serve, wait_run, wait_until, zenoh_router

REPO = Path(__file__).resolve().parents[2]
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"

pytestmark = pytest.mark.slow


def cdr_string(payload: bytes) -> str:
    """std_msgs/String from XCDR1 little endian: header, uint32 length with the NUL, bytes."""
    assert payload[:4] == b"\x00\x01\x00\x00"
    (n,) = struct.unpack_from("<I", payload, 4)
    assert payload[8 + n - 1] == 0
    return payload[8 : 8 + n - 1].decode()


@pytest.fixture
def router():
    with zenoh_router() as found:
        yield found


def test_records_and_markings_are_ros2_topics(router, tmp_path):
    session, locator = router
    got: dict[str, list[tuple[bytes, bytes | None]]] = {"records": [], "marking": []}
    lock = threading.Lock()

    def collect(topic: str):
        def on_sample(sample) -> None:
            att = sample.attachment.to_bytes() if sample.attachment is not None else None
            with lock:
                got[topic].append((sample.payload.to_bytes(), att))

        return on_sample

    subs = [
        session.declare_subscriber(
            f"7/rtm/{topic}/std_msgs::msg::dds_::String_/{STRING_HASH}", collect(topic)
        )
        for topic in got
    ]
    args = ["--no-robot", "--no-task-servers", "--ros2-domain", "7", "--zenoh-connect", locator]
    doc = example_doc("exec/pick_place.json")
    try:
        with (
            rtm_serve(tmp_path / "data", *args) as srv,
            httpx.Client(base_url=srv.url, timeout=10) as c,
        ):
            net = c.post("/api/nets", json=doc).json()
            run = c.post(
                "/api/runs", json={"net_id": net["id"], "backend": "simulated", "seed": 0}
            ).json()
            assert c.post(f"/api/runs/{run['id']}/start").status_code == 200
            final = wait_run(c, run["id"], {"finished"}, 30)
            stored = c.get(f"/api/runs/{run['id']}/records").json()
            # the rmw_zenoh graph: the node and its two publishers
            tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/7/**") if r.ok]
    finally:
        for sub in subs:
            sub.undeclare()
    stored = stored.get("records", stored) if isinstance(stored, dict) else stored
    wait_until(lambda: len(got["records"]) >= len(stored), 10, "every record on /rtm/records")
    with lock:
        records = [json.loads(cdr_string(p)) for p, _ in got["records"]]
        markings = [json.loads(cdr_string(p)) for p, _ in got["marking"]]
        attachments = [a for _, a in got["records"]]
    assert [r["seq"] for r in records] == [r["seq"] for r in stored]
    assert all(r["run"] == run["id"] for r in records)
    assert [{k: v for k, v in r.items() if k != "run"} for r in records] == stored
    assert records[-1]["type"] == "run_finished" and records[-1]["reason"] == "goal"  # seed 0
    # attachment: int64 sequence number, int64 timestamp (ns), 16, 16-byte GID
    unpacked = [struct.unpack("<qqB16s", a) for a in attachments]
    assert all(len(a) == 33 for a in attachments)
    assert [u[0] for u in unpacked] == list(range(1, len(unpacked) + 1))
    assert all(u[2] == 16 for u in unpacked) and len({u[3] for u in unpacked}) == 1
    assert all(abs(u[1] / 1e9 - time.time()) < 600 for u in unpacked)
    fired = [r["transition"] for r in records if r["type"] == "fired"]
    assert [m["transition"] for m in markings] == fired == ["t_start", "t_located", "t_grasped"]
    assert markings[0]["marking"] == {"locate": 1} and markings[0]["run"] == run["id"]
    assert markings[-1]["marking"] == final["marking"] == {"done": 1}
    node = [t for t in tokens if t.split("/")[5] == "NN"]
    assert len(node) == 1 and node[0].endswith("/0/0/NN/%/%/rtm")
    zid = node[0].split("/")[2]
    publishers = sorted(t.split("/")[9] for t in tokens if t.split("/")[5] == "MP")
    assert publishers == ["%rtm%marking", "%rtm%records"]
    assert all(t.split("/")[2] == zid for t in tokens)
    assert all(
        t.endswith(f"/std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,")
        for t in tokens
        if "MP" in t.split("/")
    )


def test_ros2_topics_need_both_flags(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--data", str(tmp_path), "--ros2-domain", "3"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 2 and "--zenoh-connect" in r.stderr and "Traceback" not in r.stderr
    with pytest.raises(NetError, match=r"ros2_domain: bad value 999: not a ROS domain id"):
        load_settings(env={}, ros2_domain=999, zenoh_connect="tcp/127.0.0.1:1")


@pytest.mark.anyio
async def test_bridge_style_uses_ros_names_as_keys(router, services, client):
    from backend.services.ros2_topics import Ros2Topics

    session, locator = router
    got: dict[str, list] = {"rtm/records": [], "rtm/marking": []}
    subs = [
        session.declare_subscriber(
            key, lambda s, key=key: got[key].append((s.payload.to_bytes(), s.attachment))
        )
        for key in got
    ]
    topics = Ros2Topics(services.runs, domain=0, connect=(locator,), style="bridge")
    topics.start()
    try:
        doc = example_doc("exec/pick_place.json")
        net = (await client.post("/api/nets", json=doc)).json()
        body = {"net_id": net["id"], "backend": "simulated", "seed": 0, "time_scale": 0.0}
        run = (await client.post("/api/runs", json=body)).json()
        assert (await client.post(f"/api/runs/{run['id']}/start")).status_code == 200
        await await_run(client, run["id"], {"finished"}, 10)
        n = len((await client.get(f"/api/runs/{run['id']}/records")).json())
        await asyncio.to_thread(wait_until, lambda: len(got["rtm/records"]) >= n, 10, "records")
        tokens = list(session.liveliness().get("@ros2_lv/**", timeout=1.0))
    finally:
        topics.close()
        for sub in subs:
            sub.undeclare()
    records = [json.loads(cdr_string(p)) for p, _ in got["rtm/records"]]
    assert records[-1]["type"] == "run_finished" and all(a is None for _, a in got["rtm/records"])
    markings = [json.loads(cdr_string(p)) for p, _ in got["rtm/marking"]]
    assert [m["transition"] for m in markings] == ["t_start", "t_located", "t_grasped"]
    assert tokens == []  # the bridge, not rtm, declares the ROS graph
