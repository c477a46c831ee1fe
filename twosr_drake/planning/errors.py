"""The error the VMMP planner raises when a stage cannot produce its output."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any


class PlanningError(RuntimeError):
    """A VMMP stage failed. The message's first line is short, ``<stage>: <reason>``; the
    details (the work spent, where it got stuck, what the guide found, the figures drawn)
    follow one per line, indented, so a terminal shows the verdict at once.

    An error is complete when raised and not changed after: a caller with more to say (the
    guide's errors, the figures drawn) raises ``extended(...)``, a new error, from it.

    Args:
        stage: the stage that failed ("voronoi", "traversable", "paths", "coordination",
            "smoothing", "fitting", "keyconfigs", "execution").
        reason: what failed, in a few words a user can act on.
        pose: the [x, y, theta] where the planner got stuck, when there is one (for figures).
        partial: the outputs of the stages that ran before the failure, stage output name ->
            value (pipeline.plan_vmmp gives them; twosr plan draws them with the failing place
            marked); read-only.
        details: more lines about the failure.
    """

    def __init__(
        self,
        stage: str,
        reason: str,
        pose=None,
        partial: Mapping[str, Any] | None = None,
        details: Iterable[str] = (),
    ):
        self.stage = stage
        self.reason = reason
        self.pose = pose
        self.partial: Mapping[str, Any] = MappingProxyType(dict(partial or {}))
        self.details: tuple[str, ...] = tuple(details)
        super().__init__("\n".join([self.summary, *(f"  {line}" for line in self.details)]))

    @property
    def summary(self) -> str:
        """The first line: ``<stage>: <reason>``."""
        return f"{self.stage}: {self.reason}"

    def extended(
        self, details: Iterable[str] = (), partial: Mapping[str, Any] | None = None
    ) -> PlanningError:
        """A new error of this stage, reason and pose: this one's details, then ``details``;
        this one's stage outputs, updated by ``partial``."""
        return PlanningError(
            self.stage,
            self.reason,
            pose=self.pose,
            partial={**self.partial, **(partial or {})},
            details=[*self.details, *details],
        )
