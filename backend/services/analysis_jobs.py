"""The analyses of stored nets as jobs: submit, wait, look up, cancel.

The routes of ``/api/nets/{id}/analysis/*`` and ``/api/jobs`` call this
service only; it reads the net from the store, checks the parameters against
the catalogue (:mod:`backend.analysis.catalogue`) before a job process is
started, and reports a failed or late analysis as a service error.
"""

from __future__ import annotations

from pydantic import JsonValue

from backend.analysis.catalogue import PARAMS, RESULTS, JobRequest, Params, Result, parse_params
from backend.petri.errors import NetError
from backend.services.errors import Failed, TimedOut
from backend.services.jobs import Job, JobManager, JobState, JobView
from backend.store import NotFound, Store

__all__ = [
    "PARAMS",
    "RESULTS",
    "SYNC_TIMEOUT_S",
    "AnalysisService",
    "JobRequest",
    "JobView",
    "Params",
    "Result",
]

SYNC_TIMEOUT_S = 600.0
"""A synchronous analysis (``POST .../analysis/{kind}``) is cancelled after this."""


class AnalysisService:
    """Analysis jobs of the nets in ``store``, run by ``jobs``."""

    def __init__(self, store: Store, jobs: JobManager) -> None:
        self.store = store
        self.jobs = jobs

    def submit(self, net_id: str, params: Params) -> Job:
        """Start ``params.kind`` on the newest revision of ``net_id``."""
        rec = self.store.get_net(net_id)
        return self.jobs.submit(params.kind, net_id, rec.document, params.model_dump(mode="json"))

    def run(
        self, net_id: str, kind: str, params: Params | dict[str, JsonValue] | None, timeout_s: float
    ) -> Result:
        """Run an analysis and wait for its result (blocking: call it from a
        worker thread).

        Raises:
            NotFound: no net ``net_id`` or no analysis ``kind``.
            NetError: bad parameters or a net the analysis refuses.
            TimedOut: not done in ``timeout_s`` (the job is cancelled).
            Failed: the analysis failed for another reason.
        """
        if not isinstance(params, Params):
            try:
                params = parse_params(kind, params)
            except NetError as err:
                if err.element == "kind":
                    raise NotFound("analysis", kind) from None
                raise
        job = self.submit(net_id, params)
        self.jobs.wait(job, timeout_s)
        if job.state is JobState.DONE:
            return RESULTS[params.kind].model_validate(job.result)
        error = job.error
        if job.state is JobState.FAILED and error is not None and error["code"] == "bad_input":
            raise NetError(error.get("element"), error.get("problem") or "bad input")
        if job.state in (JobState.RUNNING, JobState.QUEUED):  # queued: the pool was busy
            self.jobs.cancel(job.id)
            raise TimedOut(
                f"{kind} analysis did not finish in {timeout_s:.0f} s; use /api/nets/{net_id}/jobs",
                element=f"analysis {kind}",
            )
        raise Failed(error["message"] if error else "analysis failed", code="analysis_error")

    def job(self, job_id: str) -> Job:
        """The job ``job_id``; NotFound when unknown (or forgotten)."""
        job = self.jobs.get(job_id)
        if job is None:
            raise NotFound("job", job_id)
        return job

    def cancel(self, job_id: str) -> Job:
        """Cancel ``job_id`` (a finished job stays as it is)."""
        self.job(job_id)
        return self.jobs.cancel(job_id) or self.job(job_id)
