"""VMMP: Voronoi-assisted Motion and Morphology Planning (paper section 4).

``plan_vmmp`` and ``VmmpPlan`` (twosr_drake.planning.pipeline) are imported on first use, so
that importing ``twosr_drake.planning.errors`` (the ``twosr`` command line catches its
PlanningError) does not import the whole planner.
"""

from typing import TYPE_CHECKING, Any

from twosr_drake.planning.errors import PlanningError

if TYPE_CHECKING:
    from twosr_drake.planning.pipeline import VmmpPlan, plan_vmmp

__all__ = ["PlanningError", "VmmpPlan", "plan_vmmp"]

_LAZY = ("VmmpPlan", "plan_vmmp")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from twosr_drake.planning import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
