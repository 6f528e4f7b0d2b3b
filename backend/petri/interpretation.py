"""The robotic task interpretation of a net (paper II.A-B, III.A).

An RTM is the triple (R, E, A): resources (places), events E, primitive
actions A partitioned among the primitive tasks Pi (a subset of R). Each
primitive-task place lists its alternative primitive actions; each transition
may carry a logical condition over E; each primitive task names its success
exit and its error exit(s) (paper II.B: "two output transitions: one
corresponding to a successful completion of the primitive task, another to an
exit upon an error situation").
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.petri.net import ElementId

Probability = Annotated[float, Field(ge=0.0, le=1.0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ProblemElementTrial(_Model):
    """One row of the trial table of eqs. (1)-(4): for problem element f, the
    measured R(phi, f) and cost(phi, f)."""

    element: str = Field(min_length=1)
    reliability: Probability
    cost: float = Field(ge=0.0)


class PrimitiveAction(_Model):
    """One alternative implementation (algorithm) of a primitive task."""

    name: ElementId
    cost: float = Field(default=0.0, ge=0.0)
    reliability: Probability = 1.0
    mean_duration_s: float | None = Field(default=None, gt=0.0)
    location: str | None = Field(
        default=None, description="name of the PN Task Server hosting the action"
    )
    parameters: dict[str, JsonValue] = Field(
        default_factory=dict, description="the action's parameters, sent with each request"
    )
    trials: tuple[ProblemElementTrial, ...] = ()


class PrimitiveTask(_Model):
    place: ElementId
    actions: tuple[PrimitiveAction, ...] = Field(min_length=1)
    success_transitions: tuple[ElementId, ...] = ()
    failure_transitions: tuple[ElementId, ...] = ()
    error_transitions: tuple[ElementId, ...] = ()
    required_reliability: Probability | None = Field(default=None, description="R_d of eq. (2)")


class Interpretation(_Model):
    events: tuple[ElementId, ...] = ()
    primitive_tasks: tuple[PrimitiveTask, ...] = ()
    conditions: dict[ElementId, str] = Field(
        default_factory=dict, description="transition id -> condition over the events"
    )
    hidden: tuple[ElementId, ...] = Field(
        default=(), description="elements of error-recovery branches hidden in the display"
    )
    goal_marking: dict[ElementId, int] | None = Field(
        default=None, description="places and token counts that mark task completion"
    )
    step_place: ElementId | None = Field(
        default=None, description="control place that gates step-by-step execution"
    )

    def task_for_place(self, place_id: str) -> PrimitiveTask | None:
        for task in self.primitive_tasks:
            if task.place == place_id:
                return task
        return None
