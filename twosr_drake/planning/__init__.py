"""VMMP: Voronoi-assisted Motion and Morphology Planning (paper section 4)."""

from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.pipeline import VmmpPlan, plan_vmmp

__all__ = ["PlanningError", "VmmpPlan", "plan_vmmp"]
