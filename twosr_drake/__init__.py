"""twosr-drake: the 2SR shape-shifting, variable-stiffness robot as a Drake systems diagram.

The package holds the model and the math (parameters, geometry, kinematics, thermal model,
control, planning) as plain numpy/scipy/shapely code; the Drake LeafSystems live in
``twosr_drake.systems``, the diagram builders in ``twosr_drake.diagrams`` and the hardware
link in ``twosr_drake.hardware_interface``.
"""

__version__ = "0.1.0"
