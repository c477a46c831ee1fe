"""Drake LeafSystems of the 2SR robot, one per module, thin over ``twosr_drake``."""
