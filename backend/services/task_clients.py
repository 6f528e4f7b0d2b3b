"""The task-server clients a run needs, for the service's runs and ``rtm run``."""

from __future__ import annotations

from backend.executor import LocationMap
from backend.petri.document import NetDocument
from backend.taskserver.client import TaskServerClient
from backend.taskserver.transports import client_of


def task_server_clients(
    doc: NetDocument, locations: LocationMap, connect_timeout_s: float
) -> dict[str, TaskServerClient]:
    """A client (by the location file's transport) for every task server
    the location map routes one of the net's primitive actions to; servers
    the net does not use get none, so a run never waits on them."""
    used = {
        locations.server_for(task.place, a.name, a.location)
        for task in doc.interpretation.primitive_tasks
        for a in task.actions
    }
    return {
        name: client_of(name, addr, connect_timeout_s)
        for name, addr in sorted(locations.servers.items())
        if name in used
    }
