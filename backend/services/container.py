"""The service container: one store, one net service, one job manager, the
run manager, and (once the server's event loop runs) the local processes and
the task-server health probes; built once per server process."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from backend.executor import LocationMap, load_locations
from backend.services.analysis_jobs import AnalysisService
from backend.services.conformance import ConformanceService
from backend.services.exports import ROBOT_TRACE, RunExports
from backend.services.jobs import JobManager
from backend.services.nets import NetService
from backend.services.processes import Supervisor, load_local, merge_locations
from backend.services.runs import RunManager
from backend.services.runs_health import HealthMonitor
from backend.services.series import SeriesManager
from backend.services.settings import REPO_ROOT, Settings
from backend.store import Store

if TYPE_CHECKING:  # imported when --ros2-domain asks for it (zenoh is heavy)
    from backend.services.ros2_topics import Ros2Topics

log = logging.getLogger("rtm.services")

DB_NAME = "rtm.sqlite3"


@dataclass
class Services:
    settings: Settings
    store: Store
    nets: NetService
    jobs: JobManager
    runs: RunManager = field(init=False)
    series: SeriesManager = field(init=False)
    analyses: AnalysisService = field(init=False)
    conformance: ConformanceService = field(init=False)
    exports: RunExports = field(init=False)
    supervisor: Supervisor | None = None
    health: HealthMonitor | None = None
    configured_locations: LocationMap | None = None
    ros2_topics: Ros2Topics | None = None
    """Publishes records and markings as ROS 2 topics (``--ros2-domain``)."""

    @classmethod
    def open(cls, settings: Settings) -> Services:
        settings.data.mkdir(parents=True, exist_ok=True)
        # Bad configuration fails here, before anything is started.
        configured = load_locations(settings.locations) if settings.locations else None
        local = None
        if settings.local_processes is not None and settings.local_processes.is_file():
            local = load_local(settings.local_processes)
        store = Store(settings.data / DB_NAME)
        nets = NetService(store)
        services = cls(settings, store, nets, _jobs(settings), configured_locations=configured)
        if local is not None:
            services.supervisor = Supervisor(
                local,
                settings.data,
                REPO_ROOT,
                viser_port=settings.viser_port,
                start_robot=settings.start_robot,
                start_task_servers=settings.start_task_servers,
            )
        services.runs = RunManager(store, services.locations)
        services.analyses = AnalysisService(store, services.jobs)
        services.conformance = ConformanceService(nets, services.runs)
        services.exports = RunExports(services.runs, settings.data / ROBOT_TRACE)
        services.runs.recover()
        services.series = SeriesManager(store, services.runs)
        services._first_start()
        return services

    def locations(self) -> LocationMap:
        """The location map runs use: the local task servers that are up, with
        the configured location file (``--locations``) taking precedence."""
        local = self.supervisor.location_map() if self.supervisor else LocationMap()
        return merge_locations(local, self.configured_locations)

    def start_background(self) -> None:
        """Start the local processes (blocking until ready) and the health
        probes; called from the server's lifespan, in the main thread."""
        if self.supervisor is not None:
            self.supervisor.start()
        self.health = HealthMonitor(self.locations)
        self.health.start()
        if self.settings.ros2_domain is not None and self.settings.zenoh_connect:
            from backend.services.ros2_topics import Ros2Topics

            topics = Ros2Topics(
                self.runs,
                domain=self.settings.ros2_domain,
                style=self.settings.ros2_style,
                connect=(self.settings.zenoh_connect,),
                zenoh_config=str(self.settings.zenoh_config)
                if self.settings.zenoh_config
                else None,
            )
            topics.start()
            self.ros2_topics = topics
        # after the task servers are up: a series left running goes on
        self.series.recover()

    async def stop_background(self) -> None:
        """Stop driving series, interrupt live runs, stop the probes, then the
        local processes."""
        await self.series.shutdown()
        await self.runs.shutdown()
        if self.health is not None:
            await self.health.stop()
        if self.ros2_topics is not None:
            self.ros2_topics.close()
            self.ros2_topics = None
        if self.supervisor is not None:
            self.supervisor.stop()

    def _first_start(self) -> None:
        if self.store.meta("seeded") is None:
            created = []
            if self.settings.examples and self.settings.examples.is_dir():
                created = self.nets.seed_examples(self.settings.examples)
            self.store.set_meta("seeded", ",".join(created))
            log.info("first start: loaded %d example nets", len(created))

    def close(self) -> None:
        if self.supervisor is not None:
            self.supervisor.stop()
        self.jobs.shutdown()
        self.store.close()


def _jobs(settings: Settings) -> JobManager:
    """The analysis pool the settings ask for (docs/security.md, work limits)."""
    mb = settings.analysis_memory_mb
    return JobManager(
        max_workers=settings.analysis_workers,
        memory_limit_bytes="default" if mb is None else (mb * 2**20 or None),
    )
