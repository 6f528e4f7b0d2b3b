"""What the example scripts share: the client of the service at $RTM_URL
(with the token of $RTM_API_TOKEN), waiting for a run to end, the learned
actions as text, and one clear line and exit code 2 instead of a traceback
when the service is not there, refuses a request, or a file cannot be read
(the house rule for bad input, as for ``rtm``)."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypedDict

import httpx
from pydantic import JsonValue

DEFAULT_URL = "http://127.0.0.1:8000"


def service_url() -> str:
    """The service's address: $RTM_URL, by default rtm serve's."""
    return os.environ.get("RTM_URL", DEFAULT_URL)


def api_client(timeout_s: float = 30.0) -> httpx.Client:
    """An HTTP client of the service, sending $RTM_API_TOKEN when it is set."""
    token = os.environ.get("RTM_API_TOKEN")
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return httpx.Client(base_url=service_url(), headers=headers, timeout=timeout_s)


def wait_run(
    api: httpx.Client, run_id: str, timeout_s: float, states: tuple[str, ...] = ("running",)
) -> dict[str, JsonValue] | None:
    """The run's view once its state has left ``states``; None after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while (view := api.get(f"/api/runs/{run_id}").json())["state"] in states:
        if time.monotonic() > deadline:
            return None
        time.sleep(0.02)
    return view


class LearnedAction(TypedDict):
    """One action of a primitive task in ``GET /api/nets/{id}/learning`` (the keys printed)."""

    name: str
    probability: float  # p_i, eq. (9)
    estimate: float  # R_hat_i, eq. (8)
    reliability: float  # the a priori R_i
    trials: int
    J: float  # 1 - R + rho C, eq. (5), a priori
    J_hat: float  # the same with R_hat


def print_learned_actions(actions: list[LearnedAction], *, a_priori_j: bool = False) -> None:
    """One line per action of a learned primitive task: p, R_hat, the
    trials and J, the learned J_hat beside the a priori J when ``a_priori_j``."""
    for a in actions:
        j = f"J_hat={a['J_hat']:.3f} (a priori J={a['J']:.3f})" if a_priori_j else f"J={a['J']:.3f}"
        print(
            f"  {a['name']}: p={a['probability']:.3f} R_hat={a['estimate']:.3f} "
            f"(a priori R={a['reliability']}) trials={a['trials']} {j}"
        )


def run_main(main: Callable[[], int], script: str) -> None:
    """``sys.exit(main())``, with the usual failures as one line on stderr."""
    name = Path(script).name
    url = service_url()
    try:
        code = main()
    except httpx.HTTPStatusError as err:
        req, resp = err.request, err.response
        try:
            detail = resp.json()["error"]["message"]
        except (ValueError, KeyError, TypeError):
            detail = resp.text[:500]
        code = _fail(name, f"{req.method} {req.url.path} -> {resp.status_code}: {detail}")
    except httpx.HTTPError as err:
        code = _fail(name, f"no service at {url}: {err}")
    except TimeoutError as err:  # an OSError, but one of ours: its message says it all
        code = _fail(name, str(err))
    except OSError as err:
        code = _fail(name, f"{err.filename or ''}: {err.strerror or err}")
    except json.JSONDecodeError as err:
        code = _fail(name, f"not JSON: {err}")
    sys.exit(code)


def _fail(name: str, message: str) -> int:
    print(f"{name}: {message}", file=sys.stderr)
    return 2
