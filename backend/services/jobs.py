"""Background analysis jobs: one child process each, with progress and cancel.

A job runs in a process of its own (multiprocessing, spawn start method) so
that neither its CPU time nor Python's global interpreter lock slows the
server's other requests; cancel terminates the process. Progress and the
result come back over a queue read by one thread per job.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
import time
import traceback
import uuid
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class JobState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


FINAL = {JobState.DONE, JobState.FAILED, JobState.CANCELLED}


def _child(kind: str, document: dict[str, Any], params: dict[str, Any], out: Any) -> None:
    from backend.petri.errors import NetError
    from backend.services.analyses import run_analysis

    last = [0.0]

    def progress(stage: str, count: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.1:
            last[0] = now
            out.put(("progress", {"stage": stage, "count": int(count)}))

    try:
        out.put(("done", run_analysis(kind, document, params, progress)))
    except NetError as err:
        out.put(("failed", {"code": "bad_input", **err.to_dict()}))
    except Exception as err:  # reported to the client as a failed job, never a 500
        out.put(
            (
                "failed",
                {
                    "code": "analysis_error",
                    "message": f"{type(err).__name__}: {err}",
                    "detail": traceback.format_exc(limit=3),
                },
            )
        )


@dataclass
class Job:
    id: str
    kind: str
    net_id: str
    state: JobState = JobState.QUEUED
    progress: dict[str, Any] = field(default_factory=dict)
    result: Any = None
    error: dict[str, Any] | None = None
    created_at: float = field(default_factory=time.time)
    finished: threading.Event = field(default_factory=threading.Event)
    _process: Any = None

    def public(self, with_result: bool = True) -> dict[str, Any]:
        return {
            "job_id": self.id,
            "kind": self.kind,
            "net_id": self.net_id,
            "state": self.state.value,
            "progress": self.progress,
            "result": self.result if with_result else None,
            "error": self.error,
        }


class JobManager:
    def __init__(self, max_finished: int = 200) -> None:
        self._ctx = mp.get_context("spawn")
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._max_finished = max_finished

    def submit(
        self, kind: str, net_id: str, document: dict[str, Any], params: dict[str, Any]
    ) -> Job:
        job = Job(id=uuid.uuid4().hex[:12], kind=kind, net_id=net_id)
        out = self._ctx.Queue()
        proc = self._ctx.Process(target=_child, args=(kind, document, params, out), daemon=True)
        job._process = proc
        with self._lock:
            self._jobs[job.id] = job
            self._trim()
        proc.start()
        job.state = JobState.RUNNING
        threading.Thread(target=self._watch, args=(job, out), daemon=True).start()
        return job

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
                            job.error = {
                                "code": "job_died",
                                "message": f"the analysis process exited with code {proc.exitcode}",
                            }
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
        job.finished.set()

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            return self._jobs.get(job_id)

    def cancel(self, job_id: str) -> Job | None:
        job = self.get(job_id)
        if job is None:
            return None
        if job.state not in FINAL:
            job.state = JobState.CANCELLED
            if job._process is not None and job._process.is_alive():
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
