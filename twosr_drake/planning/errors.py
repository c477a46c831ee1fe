"""The error the VMMP planner raises when a stage cannot produce its output."""

from __future__ import annotations


class PlanningError(RuntimeError):
    """A VMMP stage failed; the message reads ``<stage>: <reason>``.

    Args:
        stage: the stage that failed ("voronoi", "traversable", "paths", "coordination",
            "smoothing", "fitting", "keyconfigs", "execution").
        reason: what was missing and where (route section, pose), in words a user can act on.
        pose: the [x, y, theta] where the planner got stuck, when there is one (for figures).
        partial: the outputs of the stages that ran before the failure, stage name -> value
            (pipeline.plan_vmmp fills it; twosr plan draws them with the failing place marked).
    """

    def __init__(self, stage: str, reason: str, pose=None, partial: dict | None = None):
        self.stage = stage
        self.reason = reason
        self.pose = pose
        self.partial = partial if partial is not None else {}
        super().__init__(f"{stage}: {reason}")
