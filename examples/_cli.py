"""What the example scripts share: one clear line and exit code 2 instead of
a traceback when the service is not there, refuses a request, or a file
cannot be read (the house rule for bad input, as for ``rtm``)."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import httpx


def run_main(main: Callable[[], int], script: str) -> None:
    """``sys.exit(main())``, with the usual failures as one line on stderr."""
    name = Path(script).name
    url = os.environ.get("RTM_URL", "http://127.0.0.1:8000")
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
    except OSError as err:
        code = _fail(name, f"{err.filename or ''}: {err.strerror or err}")
    except json.JSONDecodeError as err:
        code = _fail(name, f"not JSON: {err}")
    sys.exit(code)


def _fail(name: str, message: str) -> int:
    print(f"{name}: {message}", file=sys.stderr)
    return 2
