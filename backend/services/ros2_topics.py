"""Every run's records and markings as ROS 2 topics (``rtm serve --ros2-domain``).

The service's node ``/rtm`` publishes, in rmw_zenoh's wire format (key,
CDR, attachment, liveliness tokens: :mod:`backend.zenohnet.rmw`):

* ``/rtm/records`` (``std_msgs/msg/String``): each record of each run as
  the JSON the REST API serves, with the run's id added as ``run``;
* ``/rtm/marking`` (``std_msgs/msg/String``): after each firing,
  ``{"run", "seq", "transition", "marking"}``.

So ``ros2 topic echo /rtm/records`` on an rmw_zenoh system connected to
the same router shows them. With ``style="bridge"`` the keys are
zenoh-bridge-ros2dds' (``rtm/records``), for DDS systems behind the bridge. The marking after a firing is rebuilt with the
state equation m' = m + C[:, t] (Murata 1989, eq. (6)) from the run's
``run_started`` marking, the firings and the operator's token changes, as
:func:`backend.executor.replay_markings` does for a stored log. Records are
handed over after they are stored (the run manager's listeners).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import JsonValue

from backend.petri.compiled import CompiledNet
from backend.services.run_views import StateMsg
from backend.services.runs import RunManager

log = logging.getLogger("rtm.services.ros2")

STRING = "std_msgs/msg/String"


@dataclass
class _Tracked:
    """One run's place order, incidence rows and current marking vector."""

    places: list[str]
    rows: dict[str, list[int]]
    m: list[int]


class Ros2Topics:
    """Publishes the runs of one service on ROS 2 topics over Zenoh."""

    def __init__(
        self,
        runs: RunManager,
        *,
        domain: int,
        connect: tuple[str, ...],
        style: str = "rmw_zenoh",
        zenoh_config: str | None = None,
    ) -> None:
        self.runs = runs
        self.domain = domain
        self.style = style
        self.connect = connect
        self.zenoh_config = zenoh_config
        self._session: Any = None
        self._node: Any = None
        self._records: Any = None
        self._marking: Any = None
        self._tracked: dict[str, _Tracked] = {}

    def start(self) -> None:
        """Open the session (it keeps reconnecting to its router) and the node."""
        from backend.ros2 import Interfaces
        from backend.zenohnet.rmw import RmwNode
        from backend.zenohnet.session import SessionSpec, open_session

        spec = SessionSpec(
            mode="client",
            connect=self.connect,
            config_file=self.zenoh_config,
            # the service must not die with its router: Zenoh retries in the background
            extra={"connect/exit_on_failure": {"client": False}},
        )
        self._session = open_session(spec)
        self._node = RmwNode(
            self._session,
            Interfaces(),
            domain=self.domain,
            name="rtm",
            style="bridge" if self.style == "bridge" else "rmw_zenoh",
        )
        self._records = self._node.publisher("/rtm/records", STRING)
        self._marking = self._node.publisher("/rtm/marking", STRING)
        self.runs.add_listener(self.on_records)
        log.info("ROS 2 topics /rtm/records and /rtm/marking on domain %d", self.domain)

    def close(self) -> None:
        if self.on_records in self.runs.listeners:
            self.runs.listeners.remove(self.on_records)
        if self._node is not None:
            self._node.close()
        if self._session is not None:
            self._session.close()
            self._session = None

    # ------------------------------------------------------------- records
    def _track(self, run_id: str, marking: dict[str, int]) -> _Tracked | None:
        row = self.runs.store.get_run(run_id)
        doc = self.runs.document(row.net_id, row.net_revision)
        cn = CompiledNet.from_net(doc.net)
        rows = cn.incidence.T.tolist()
        tracked = _Tracked(
            list(cn.place_ids),
            {t: rows[i] for t, i in cn.transition_index.items()},
            [marking.get(p, 0) for p in cn.place_ids],
        )
        self._tracked[run_id] = tracked
        return tracked

    def on_records(
        self, run_id: str, records: list[dict[str, JsonValue]], state: Callable[[], StateMsg]
    ) -> None:
        """The run manager's listener: publish each record, and the marking after firings."""
        for record in records:
            # the record as the REST API serves it, plus the service's run id
            self._records.publish({"data": json.dumps({**record, "run": run_id})})
            kind = record.get("type")
            tracked = self._tracked.get(run_id)
            if kind == "run_started":
                tracked = self._track(run_id, record.get("marking", {}))
            elif tracked is None:
                continue  # a run this service saw start before publishing began
            elif kind == "fired" and record.get("transition") in tracked.rows:
                row = tracked.rows[record["transition"]]
                tracked.m = [a + b for a, b in zip(tracked.m, row, strict=True)]
                marking = {p: n for p, n in zip(tracked.places, tracked.m, strict=True) if n}
                self._marking.publish(
                    {
                        "data": json.dumps(
                            {
                                "run": run_id,
                                "seq": record.get("seq"),
                                "transition": record["transition"],
                                "marking": marking,
                            }
                        )
                    }
                )
            elif kind == "token_changed" and record.get("place") in tracked.places:
                tracked.m[tracked.places.index(record["place"])] += int(record["delta"])
            elif kind == "run_finished":
                self._tracked.pop(run_id, None)
