"""The service container: one store, one net service, one job manager, and
the run manager once it is started; built once per server process."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from backend.services.jobs import JobManager
from backend.services.nets import NetService
from backend.services.settings import Settings
from backend.store import Store

log = logging.getLogger("rtm.services")

DB_NAME = "rtm.sqlite3"


@dataclass
class Services:
    settings: Settings
    store: Store
    nets: NetService
    jobs: JobManager
    extras: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def open(cls, settings: Settings) -> Services:
        settings.data.mkdir(parents=True, exist_ok=True)
        store = Store(settings.data / DB_NAME)
        nets = NetService(store)
        services = cls(settings, store, nets, JobManager())
        services._first_start()
        return services

    def _first_start(self) -> None:
        if self.store.meta("seeded") is None:
            created = []
            if self.settings.examples and self.settings.examples.is_dir():
                created = self.nets.seed_examples(self.settings.examples)
            self.store.set_meta("seeded", ",".join(created))
            log.info("first start: loaded %d example nets", len(created))

    def close(self) -> None:
        self.jobs.shutdown()
        self.store.close()
