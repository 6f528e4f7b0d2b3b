"""REST contract for nets: create, read, update with revisions, history,
restore, delete, import/export, validation; one JSON error shape."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from backend.petri import document_from_dict

pytestmark = pytest.mark.anyio

ROOT = Path(__file__).resolve().parents[2]
SMALL = {
    "name": "small",
    "net": {
        "places": [{"id": "p1", "initial_tokens": 1}, {"id": "p2"}],
        "transitions": [{"id": "t1"}],
        "arcs": [{"source": "p1", "target": "t1"}, {"source": "t1", "target": "p2"}],
    },
}


async def test_health(client: httpx.AsyncClient) -> None:
    r = await client.get("/api/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok"


async def test_first_start_loads_the_examples(client: httpx.AsyncClient) -> None:
    ids = {n["id"] for n in (await client.get("/api/nets")).json()}
    expected = {p.stem for p in (ROOT / "nets" / "examples").glob("*.json")}
    assert expected and ids == expected


async def test_create_read_update_with_revisions(client: httpx.AsyncClient) -> None:
    r = await client.post("/api/nets", json=SMALL)
    assert r.status_code == 201
    created = r.json()
    assert created["revision"] == 1 and created["id"]
    net_id = created["id"]
    got = (await client.get(f"/api/nets/{net_id}")).json()
    assert document_from_dict(got["document"]) == document_from_dict(SMALL)

    changed = json.loads(json.dumps(got["document"]))
    changed["net"]["places"][0]["initial_tokens"] = 2
    r = await client.put(f"/api/nets/{net_id}", json={"base_revision": 1, "document": changed})
    assert r.status_code == 200 and r.json()["revision"] == 2

    # a stale save is refused with the current revision, and nothing is lost
    stale = json.loads(json.dumps(got["document"]))
    stale["name"] = "someone else's edit"
    r = await client.put(f"/api/nets/{net_id}", json={"base_revision": 1, "document": stale})
    assert r.status_code == 409
    body = r.json()
    assert body["current_revision"] == 2
    assert body["error"]["code"] == "revision_conflict"
    assert body["current"]["document"]["net"]["places"][0]["initial_tokens"] == 2

    hist = (await client.get(f"/api/nets/{net_id}/history")).json()
    assert [h["revision"] for h in hist] == [1, 2]
    r = await client.post(f"/api/nets/{net_id}/restore", json={"revision": 1})
    assert r.status_code == 200 and r.json()["revision"] == 3
    assert r.json()["document"]["net"]["places"][0]["initial_tokens"] == 1
    old = (await client.get(f"/api/nets/{net_id}", params={"revision": 2})).json()
    assert old["document"]["net"]["places"][0]["initial_tokens"] == 2

    assert (await client.delete(f"/api/nets/{net_id}")).status_code == 204
    assert (await client.get(f"/api/nets/{net_id}")).status_code == 404


async def test_an_invalid_update_leaves_the_stored_net_untouched(client: httpx.AsyncClient) -> None:
    net_id = (await client.post("/api/nets", json=SMALL)).json()["id"]
    bad = json.loads(json.dumps(SMALL))
    bad["net"]["arcs"].append({"source": "p2", "target": "t9"})
    r = await client.put(f"/api/nets/{net_id}", json={"base_revision": 1, "document": bad})
    assert r.status_code == 422
    assert r.json()["error"]["element"] == "arc p2->t9"
    after = (await client.get(f"/api/nets/{net_id}")).json()
    assert after["revision"] == 1
    assert document_from_dict(after["document"]) == document_from_dict(SMALL)


@pytest.mark.parametrize(
    ("body", "status", "fragment"),
    [
        (
            {"net": {"places": [{"id": "p"}], "arcs": [{"source": "p", "target": "q"}]}},
            422,
            "target 'q' does not exist",
        ),
        (
            {"net": {"places": [{"id": "p", "initial_tokens": -3}]}},
            422,
            "net.places[p].initial_tokens",
        ),
        ({"interpretation": {"conditions": {"t": "a and"}}}, 422, "no such transition"),
    ],
)
async def test_bad_documents_get_4xx_naming_the_element(
    client: httpx.AsyncClient, body: dict, status: int, fragment: str
) -> None:
    r = await client.post("/api/nets", json=body)
    assert r.status_code == status
    assert fragment in r.json()["error"]["message"]


async def test_malformed_and_oversized_bodies(client: httpx.AsyncClient) -> None:
    r = await client.post(
        "/api/nets", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422 and r.json()["error"]["code"] == "invalid_request"
    r = await client.post(
        "/api/nets", content=b"[1, 2]", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
    r = await client.post(
        "/api/nets",
        content=b"x" * (8 * 1024 * 1024 + 1),
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 413 and r.json()["error"]["code"] == "too_large"


async def test_import_pnml_and_export_round_trip(client: httpx.AsyncClient) -> None:
    src = (ROOT / "nets" / "examples" / "puma_pick_and_place.json").read_bytes()
    r = await client.post(
        "/api/nets/import", content=src, headers={"content-type": "application/json"}
    )
    assert r.status_code == 201
    net_id = r.json()["id"]
    r = await client.get(f"/api/nets/{net_id}/export", params={"format": "pnml"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/xml")
    assert "<pnml" in r.text
    r2 = await client.post(
        "/api/nets/import", content=r.content, headers={"content-type": "application/xml"}
    )
    assert r2.status_code == 201
    assert document_from_dict(r2.json()["document"]) == document_from_dict(json.loads(src))


@pytest.mark.parametrize(
    ("content", "ctype", "status", "fragment"),
    [
        (
            b"<pnml><net id='n'><page id='g'><arc id='a' source='p' target='t'/></page></net></pnml>",
            "application/xml",
            422,
            "arc a",
        ),
        (b"<pnml", "application/xml", 422, "invalid XML"),
        (b"", "application/xml", 422, "empty body"),
        (b"{}", "text/plain", 415, "Content-Type"),
    ],
)
async def test_import_errors_are_4xx_naming_the_element(
    client: httpx.AsyncClient, content: bytes, ctype: str, status: int, fragment: str
) -> None:
    r = await client.post("/api/nets/import", content=content, headers={"content-type": ctype})
    assert r.status_code == status, r.text
    assert fragment in r.json()["error"]["message"]


async def test_validation_endpoints(client: httpx.AsyncClient) -> None:
    r = await client.post("/api/validate", json=SMALL)
    assert r.json() == {"valid": True, "error": None}
    bad = {**SMALL, "net": {**SMALL["net"], "arcs": [{"source": "p1", "target": "p2"}]}}
    r = await client.post("/api/validate", json=bad)
    assert r.json()["valid"] is False and "joins two places" in r.json()["error"]["message"]
    r = await client.post("/api/validate/condition", json={"condition": "grasped and (located"})
    body = r.json()
    assert body["valid"] is False and body["error"]["position"] == 20
    # an invalid condition's report has no events or normal form (keys as published)
    assert set(body) == {"valid", "error"}
    assert set(body["error"]) == {"element", "problem", "message", "position"}
    r = await client.post(
        "/api/validate/condition", json={"condition": "grasped or lost", "events": ["grasped"]}
    )
    assert r.json()["valid"] is False and "lost" in r.json()["error"]["message"]
    r = await client.post(
        "/api/validate/condition",
        json={"condition": "grasped and not lost", "events": ["grasped", "lost"]},
    )
    assert r.json() == {
        "valid": True,
        "error": None,
        "events": ["grasped", "lost"],
        "normalized": r.json()["normalized"],
    }
    assert "grasped" in r.json()["normalized"] and "lost" in r.json()["normalized"]


async def test_unknown_routes_and_jobs_are_json_404(client: httpx.AsyncClient) -> None:
    r = await client.get("/api/nope")
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    r = await client.get("/api/jobs/doesnotexist")
    assert r.status_code == 404 and "job" in r.json()["error"]["message"]


@pytest.mark.parametrize(
    ("content", "ctype"),
    [
        (b"\xef\xbb\xbf<pnml><net id='n'><place id='p'/></net></pnml>", "application/xml"),
        (
            "<?xml version='1.0' encoding='UTF-16'?><pnml><net id='n'><place id='p'/></net></pnml>".encode(
                "utf-16"
            ),
            "application/xml",
        ),
        (b'\xef\xbb\xbf{"net": {"places": [{"id": "p"}]}}', "application/json"),
    ],
    ids=["pnml-utf8-bom", "pnml-utf16", "json-utf8-bom"],
)
async def test_import_with_a_byte_order_mark(
    client: httpx.AsyncClient, content: bytes, ctype: str
) -> None:
    # used to be 422 "the body does not start with '<'" (or "is not a JSON object")
    r = await client.post("/api/nets/import", content=content, headers={"content-type": ctype})
    assert r.status_code == 201, r.text
    assert [p["id"] for p in r.json()["document"]["net"]["places"]] == ["p"]
