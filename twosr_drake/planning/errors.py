"""The error the VMMP planner raises when a stage cannot produce its output."""

from __future__ import annotations


class PlanningError(RuntimeError):
    """A VMMP stage failed; the message reads ``<stage>: <reason>``.

    Args:
        stage: the stage that failed ("voronoi", "traversable", "paths", "coordination",
            "smoothing", "fitting", "keyconfigs").
        reason: what was missing, in words a user can act on.
    """

    def __init__(self, stage: str, reason: str):
        self.stage = stage
        self.reason = reason
        super().__init__(f"{stage}: {reason}")
