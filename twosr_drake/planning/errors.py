"""The error the VMMP planner raises when a stage cannot produce its output."""

from __future__ import annotations


class PlanningError(RuntimeError):
    """A VMMP stage failed. The message's first line is short, ``<stage>: <reason>``; the
    details (the work spent, where it got stuck, what the guide found, the figures drawn)
    follow one per line, indented, so a terminal shows the verdict at once.

    Args:
        stage: the stage that failed ("voronoi", "traversable", "paths", "coordination",
            "smoothing", "fitting", "keyconfigs", "execution").
        reason: what failed, in a few words a user can act on.
        pose: the [x, y, theta] where the planner got stuck, when there is one (for figures).
        partial: the outputs of the stages that ran before the failure, stage name -> value
            (pipeline.plan_vmmp fills it; twosr plan draws them with the failing place marked).
        details: more lines about the failure (see ``add_detail``).
    """

    def __init__(self, stage: str, reason: str, pose=None, partial: dict | None = None,
                 details: list[str] | tuple[str, ...] = ()):
        self.stage = stage
        self.reason = reason
        self.pose = pose
        self.partial = partial if partial is not None else {}
        self.details = list(details)
        super().__init__(self._message())

    @property
    def summary(self) -> str:
        """The first line: ``<stage>: <reason>``."""
        return f"{self.stage}: {self.reason}"

    def add_detail(self, line: str) -> None:
        """Append one line of detail (the message is rebuilt)."""
        self.details.append(line)
        self.args = (self._message(),)

    def _message(self) -> str:
        return "\n".join([self.summary, *(f"  {line}" for line in self.details)])
