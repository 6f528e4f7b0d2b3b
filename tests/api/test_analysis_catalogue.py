"""The analysis catalogue is the one source of every parameter: OpenAPI
documents each kind's parameters and result, and the CLI's options have the
API's defaults."""

from __future__ import annotations

import argparse

import httpx
import pytest

from backend.analysis.catalogue import PARAMS, RESULTS, defaults, parse_params
from backend.cli import build_parser
from backend.petri.errors import NetError

pytestmark = pytest.mark.anyio

# rtm subcommand -> analysis kind (coverability has no command of its own)
COMMANDS = {
    "analyze": "qualitative",
    "evaluate": "evaluate",
    "learn": "learn",
    "gspn": "gspn",
    "reliability": "reliability",
}


async def test_openapi_documents_every_parameter_and_result(client: httpx.AsyncClient) -> None:
    schema = (await client.get("/openapi.json")).json()
    components = schema["components"]["schemas"]
    for kind, model in PARAMS.items():
        op = schema["paths"][f"/api/nets/{{net_id}}/analysis/{kind}"]["post"]
        body = op["requestBody"]["content"]["application/json"]["schema"]
        assert body["$ref"] == f"#/components/schemas/{model.__name__}"
        props = components[model.__name__]["properties"]
        assert set(props) == set(model.model_fields), kind
        for name, prop in props.items():
            assert prop.get("description"), f"{kind}.{name} has no description"
            assert prop.get("default", None) == defaults(kind)[name], f"{kind}.{name}"
        response = op["responses"]["200"]["content"]["application/json"]["schema"]
        assert response["$ref"] == f"#/components/schemas/{RESULTS[kind].__name__}"
    jobs = schema["paths"]["/api/nets/{net_id}/jobs"]["post"]["requestBody"]
    union = jobs["content"]["application/json"]["schema"]
    assert union["discriminator"]["propertyName"] == "kind"
    assert set(union["discriminator"]["mapping"]) == set(PARAMS)


def _subcommand(name: str) -> argparse.ArgumentParser:
    parser = build_parser(name)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


@pytest.mark.parametrize(("command", "kind"), COMMANDS.items())
def test_cli_defaults_are_the_api_defaults(command: str, kind: str) -> None:
    parser = _subcommand(command)
    api = defaults(kind)
    shared = {a.dest: a for a in parser._actions if a.dest in api}
    assert shared, f"rtm {command} has none of {kind}'s parameters"
    text = parser.format_help()
    for name, action in shared.items():
        if action.required:
            continue  # the command insists on a value (learn --episodes, --seed)
        if isinstance(action, argparse._AppendAction | argparse._ExtendAction):
            # repeatable PLACE=VALUE options: none given is the API's "none"
            assert not action.default and not api[name], f"rtm {command} {name}"
            continue
        assert action.default == api[name], f"rtm {command} {name}"
        if api[name] is not None and not isinstance(api[name], list):
            shown = f"{api[name]:,}" if isinstance(api[name], int) else str(api[name])
            assert f"(default {shown})" in " ".join(text.split()), f"rtm {command} --help {name}"


def test_one_state_limit_for_the_cli_and_the_service() -> None:
    limits = {k: defaults(k)["max_states"] for k in PARAMS if "max_states" in defaults(k)}
    assert set(limits) == {"qualitative", "gspn", "reliability"}
    assert len(set(limits.values())) == 1


@pytest.mark.parametrize(
    ("kind", "raw", "element", "problem"),
    [
        ("gspn", {"tol": 0}, "params.tol", "in (0, 1)"),
        ("gspn", {"max_states": True}, "params.max_states", "integer"),
        ("evaluate", {"policy": "worst"}, "params.policy", "'best' or 'learned'"),
        ("learn", {"seed": -1}, "params.seed", "integer in [0, "),
        ("coverability", [1], "params", "JSON object"),
        ("nope", {}, "kind", "unknown analysis 'nope'"),
    ],
)
def test_bad_parameters_name_the_parameter(
    kind: str, raw: object, element: str, problem: str
) -> None:
    with pytest.raises(NetError) as err:
        parse_params(kind, raw)
    assert err.value.element == element and problem in err.value.problem
