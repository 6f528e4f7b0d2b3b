"""The Zenoh key space of one PN Task Server (docs/taskserver-protocol.md, "Zenoh").

Under the prefix ``rtm/task-server/<name>``:

=====================  ==========  ============================================
key                    Zenoh       carries
=====================  ==========  ============================================
``hello``              queryable   ``hello`` -> ``welcome`` or ``error``
``execute``            queryable   ``execute`` -> ``started``, ``error`` or the
                                   stored ``finished`` (duplicate)
``control``            queryable   ``cancel`` / ``suspend`` / ``resume`` -> ``ack``
``to/<client>``        publication ``event``, ``progress``, ``finished`` of the
                                   client's requests, in order
``heartbeat``          publication the server's ``heartbeat``
``from/<client>``      publication the client's ``heartbeat``
``alive``              liveliness  the server is up
``clients/<client>``   liveliness  the client is up
=====================  ==========  ============================================

Every query carries the client's ``hello`` as its attachment (version,
token, client id), so each one is admitted on its own: Zenoh has no
connection to admit once.
"""

from __future__ import annotations

import re

PREFIX = "rtm/task-server"
# A key chunk must not hold '/', '*', '$', '?', '#' (Zenoh key expressions).
_CHUNK = re.compile(r"[A-Za-z0-9_.:\-]+")


def check_chunk(what: str, value: str) -> str:
    """``value`` if it can be one chunk of a key, else ValueError naming ``what``."""
    if not _CHUNK.fullmatch(value):
        raise ValueError(
            f"{what} {value!r}: a Zenoh key chunk takes letters, digits and _ . : - only"
        )
    return value


class ServerKeys:
    """The keys of the task server ``name``."""

    def __init__(self, name: str) -> None:
        self.name = check_chunk("task server name", name)
        self.prefix = f"{PREFIX}/{name}"
        self.hello = f"{self.prefix}/hello"
        self.execute = f"{self.prefix}/execute"
        self.control = f"{self.prefix}/control"
        self.heartbeat = f"{self.prefix}/heartbeat"
        self.alive = f"{self.prefix}/alive"
        self.clients = f"{self.prefix}/clients/*"
        self.from_any = f"{self.prefix}/from/*"

    def to(self, client: str) -> str:
        return f"{self.prefix}/to/{client}"

    def client_alive(self, client: str) -> str:
        return f"{self.prefix}/clients/{client}"

    def from_client(self, client: str) -> str:
        return f"{self.prefix}/from/{client}"

    @staticmethod
    def last_chunk(key: str) -> str:
        return str(key).rsplit("/", 1)[-1]
