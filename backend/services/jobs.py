"""Background analysis jobs: one child process each, with progress and cancel.

A job runs in a process of its own (multiprocessing, spawn start method) so
that neither its CPU time nor Python's global interpreter lock slows the
server's other requests; cancel terminates the process. Progress and the
result come back over a queue read by one thread per job.

Work is bounded twice. At most ``max_workers`` jobs run at once (default:
the number of cores); the others wait in submission order, ``queued``. And
each job's process may map at most ``memory_limit_bytes`` (RLIMIT_AS, set
in the child before it imports anything heavy; default a quarter of the
machine's RAM): an exploration that outgrows it gets MemoryError, the job
is failed with ``memory_limit`` and a message that says so, and the service
itself is untouched.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import threading
import time
import traceback
import uuid
from collections import deque
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Literal, NotRequired

from pydantic import BaseModel, JsonValue
from typing_extensions import TypedDict  # pydantic reads typing's only from Python 3.12


class JobState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


FINAL = {JobState.DONE, JobState.FAILED, JobState.CANCELLED}


class JobProgress(TypedDict, total=False):
    """How far a running analysis is: its stage and the markings (or nodes,
    episodes) it has counted; empty until the first report."""

    stage: str
    count: int


class JobError(TypedDict):
    """Why a job failed: ``bad_input`` (a NetError naming the element and
    problem), ``memory_limit``, ``analysis_error`` (with a short traceback)
    or ``job_died``."""

    code: str
    message: str
    element: NotRequired[str | None]
    problem: NotRequired[str | None]
    detail: NotRequired[str]


class JobView(BaseModel):
    """An analysis job: its state, progress and, once done, its result (the
    kind's result model of the catalogue, as JSON) or its error."""

    job_id: str
    kind: str
    net_id: str
    state: Literal["queued", "running", "done", "failed", "cancelled"]
    progress: JobProgress
    result: JsonValue = None
    error: JobError | None = None


MEMORY_FRACTION = 0.25


def machine_memory_bytes() -> int | None:
    """Physical memory of this machine, or None where it cannot be told."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def default_memory_limit() -> int | None:
    total = machine_memory_bytes()
    return int(total * MEMORY_FRACTION) if total else None


def _limit_memory(limit: int | None) -> None:
    if limit is None:
        return
    try:
        import resource
    except ImportError:  # not on POSIX: no limit to set
        return
    _soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _memory_message(limit: int | None) -> str:
    size = f"{limit / 2**20:,.0f} MiB" if limit else "the memory limit"
    return (
        f"the analysis needed more than {size}, the memory limit of one analysis job "
        "(analysis_memory_mb); bound it (max_states) or raise the limit"
    )


def _exit_with_parent() -> None:
    """End this job's process as soon as the service that started it is gone.

    multiprocessing hands a spawned child the read end of a pipe whose other
    end only the parent holds (``parent_process().sentinel``): it turns
    readable when the parent exits, also by SIGKILL. A daemon thread waits
    on it, so an exploration never outlives its service. (PR_SET_PDEATHSIG
    would fire when the parent's *thread* that started the job ends, and
    jobs are started from the server's worker threads.)"""
    from multiprocessing.connection import wait

    parent = mp.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def watch() -> None:
        wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _child(
    kind: str,
    document: dict[str, JsonValue],
    params: dict[str, JsonValue],
    out: Any,
    memory_limit: int | None = None,
) -> None:
    _exit_with_parent()
    _limit_memory(memory_limit)
    from backend.petri.errors import NetError
    from backend.services.analyses import run_analysis

    last = [0.0]

    def progress(stage: str, count: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.1:
            last[0] = now
            out.put(("progress", JobProgress(stage=stage, count=int(count))))

    try:
        out.put(("done", run_analysis(kind, document, params, progress)))
    except NetError as err:
        named = err.to_dict()
        out.put(
            (
                "failed",
                JobError(
                    code="bad_input",
                    element=named["element"],
                    problem=named["problem"],
                    message=str(err),
                ),
            )
        )
    except MemoryError:
        out.put(("failed", JobError(code="memory_limit", message=_memory_message(memory_limit))))
    except Exception as err:  # reported to the client as a failed job, never a 500
        out.put(
            (
                "failed",
                JobError(
                    code="analysis_error",
                    message=f"{type(err).__name__}: {err}",
                    detail=traceback.format_exc(limit=3),
                ),
            )
        )


@dataclass
class Job:
    id: str
    kind: str
    net_id: str
    state: JobState = JobState.QUEUED
    progress: JobProgress = field(default_factory=lambda: JobProgress())
    result: JsonValue = None
    error: JobError | None = None
    created_at: float = field(default_factory=time.time)
    finished: threading.Event = field(default_factory=threading.Event)
    _process: Any = None

    def public(self, with_result: bool = True) -> JobView:
        return JobView(
            job_id=self.id,
            kind=self.kind,
            net_id=self.net_id,
            state=self.state.value,
            progress=self.progress,
            result=self.result if with_result else None,
            error=self.error,
        )


class JobManager:
    """Jobs behind a pool of ``max_workers`` processes (0: one per core),
    each limited to ``memory_limit_bytes`` of address space (None: no limit;
    default: :data:`MEMORY_FRACTION` of the machine's RAM)."""

    def __init__(
        self,
        max_finished: int = 200,
        max_workers: int = 0,
        memory_limit_bytes: int | Literal["default"] | None = "default",
    ) -> None:
        self._ctx = mp.get_context("spawn")
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._max_finished = max_finished
        self.max_workers = max_workers or os.cpu_count() or 1
        self.memory_limit = (
            default_memory_limit() if memory_limit_bytes == "default" else memory_limit_bytes
        )
        self._waiting: deque[tuple[Job, tuple[Any, ...]]] = deque()
        self._running = 0

    def submit(
        self, kind: str, net_id: str, document: dict[str, JsonValue], params: dict[str, JsonValue]
    ) -> Job:
        """Queue a job; it starts at once when a worker is free."""
        job = Job(id=uuid.uuid4().hex[:12], kind=kind, net_id=net_id)
        with self._lock:
            self._jobs[job.id] = job
            self._trim()
            self._waiting.append((job, (kind, document, params)))
        self._start_waiting()
        return job

    def _start_waiting(self) -> None:
        """Start queued jobs while workers are free, oldest first."""
        while True:
            with self._lock:
                if self._running >= self.max_workers or not self._waiting:
                    return
                job, (kind, document, params) = self._waiting.popleft()
                if job.state is not JobState.QUEUED:  # cancelled while it waited
                    continue
                self._running += 1
                job.state = JobState.RUNNING
            out = self._ctx.Queue()
            proc = self._ctx.Process(
                target=_child, args=(kind, document, params, out, self.memory_limit), daemon=True
            )
            job._process = proc
            try:
                proc.start()
            except OSError as err:  # no process to be had: the job fails, the pool goes on
                job.state = JobState.FAILED
                job.error = JobError(code="job_died", message=f"cannot start a process: {err}")
                self._release(job)
                continue
            with self._lock:
                cancelled = job.state is JobState.CANCELLED
            if cancelled:  # cancelled between the pool's pick and the start
                proc.terminate()
            threading.Thread(target=self._watch, args=(job, out), daemon=True).start()

    def _release(self, job: Job) -> None:
        with self._lock:
            self._running -= 1
        job.finished.set()

    def _watch(self, job: Job, out: Any) -> None:
        proc = job._process
        while True:
            try:
                kind, payload = out.get(timeout=0.2)
            except queue.Empty:
                if not proc.is_alive():
                    try:  # the last message may arrive just after the exit
                        kind, payload = out.get(timeout=0.5)
                    except queue.Empty:
                        if job.state not in FINAL:
                            job.state = JobState.FAILED
                            job.error = self._death(proc.exitcode)
                        break
                else:
                    continue
            if kind == "progress":
                job.progress = payload
                continue
            if job.state is JobState.CANCELLED:
                break
            if kind == "done":
                job.result = payload
                job.state = JobState.DONE
            else:
                job.error = payload
                job.state = JobState.FAILED
            break
        proc.join(timeout=5)
        self._release(job)
        self._start_waiting()

    def _death(self, exitcode: int | None) -> JobError:
        """Why a job's process ended without a word: a native allocation
        that hit the memory limit aborts the process instead of raising."""
        message = f"the analysis process exited with code {exitcode}"
        if self.memory_limit is not None and exitcode is not None and exitcode < 0:
            size = f"{self.memory_limit / 2**20:,.0f} MiB"
            message += f" (signal {-exitcode}; perhaps it hit the memory limit of {size})"
        return JobError(code="job_died", message=message)

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            return self._jobs.get(job_id)

    def cancel(self, job_id: str) -> Job | None:
        job = self.get(job_id)
        if job is None:
            return None
        with self._lock:
            if job.state in FINAL:
                return job
            waiting = job.state is JobState.QUEUED
            job.state = JobState.CANCELLED
        if waiting:  # never started: nothing to terminate, no worker to free
            job.finished.set()
        elif job._process is not None and job._process.is_alive():
            job._process.terminate()
        return job

    def wait(self, job: Job, timeout: float | None = None) -> Job:
        job.finished.wait(timeout)
        return job

    def shutdown(self) -> None:
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            if job.state not in FINAL:
                self.cancel(job.id)

    def _trim(self) -> None:
        done = [j for j in self._jobs.values() if j.state in FINAL]
        for j in sorted(done, key=lambda j: j.created_at)[: max(0, len(done) - self._max_finished)]:
            del self._jobs[j.id]
