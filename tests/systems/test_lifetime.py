"""Every LeafSystem of the package is freed once nothing refers to it, alone and in a diagram.

pydrake keeps callbacks in C++, where Python's garbage collector cannot see a cycle through
them; these tests hold only weak references and check the objects are gone after
``gc.collect()``.
"""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from twosr_drake.grasping import plan_grasp
from twosr_drake.noise import NoiseParams
from twosr_drake.params import Params
from twosr_drake.systems.hardware_station_interface import LUHardwareInterface
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.systems.mm_controller import MotionMorphologyController
from twosr_drake.systems.mocap_object_pose import MocapObjectPose
from twosr_drake.systems.mocap_sensor import MocapSensor
from twosr_drake.systems.mpc import ModeSwitchedMPC
from twosr_drake.systems.object_contact import ObjectContact
from twosr_drake.systems.plant import HybridKinematicPlant
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.task_supervisor import TaskSupervisor
from twosr_drake.systems.thermal_bridge import ThermalBridge
from twosr_drake.systems.transport_controller import TransportController
from twosr_drake.systems.vmmp_source import VmmpTrajectorySource

PARAMS = Params()
_DISC = 0.08 * np.column_stack(
    [
        np.cos(np.linspace(0, 6.28, 40, endpoint=False)),
        np.sin(np.linspace(0, 6.28, 40, endpoint=False)),
    ]
)
_PATH = np.column_stack([np.linspace(0, 0.5, 10), np.zeros(10), np.zeros(10)])
MAKERS = {
    "object_contact": lambda: ObjectContact(
        _DISC, [0, 0, 0], robot=PARAMS.robot, params=PARAMS.object
    ),
    "task_supervisor": lambda: TaskSupervisor(
        plan_grasp(_DISC, [0, 0, 0], 0.0), [0.5, 0.0], PARAMS, initial_goal=np.zeros(5)
    ),
    "transport_controller": lambda: TransportController(_PATH, 0.06, PARAMS),
    "object_mocap": lambda: MocapObjectPose(None, [0, 0, 0], 0.2),
    "plant": lambda: HybridKinematicPlant(PARAMS.robot),
    "thermal_bridge": lambda: ThermalBridge(PARAMS.thermal),
    "stiffness_fsm": lambda: StiffnessFSM(PARAMS.fsm),
    "mm_controller": lambda: MotionMorphologyController(PARAMS),
    "mpc": lambda: ModeSwitchedMPC(PARAMS),
    "vmmp_source": lambda: VmmpTrajectorySource(np.zeros((2, 5)), PARAMS),
    "mocap_sensor": lambda: MocapSensor(NoiseParams(preset="measured"), 0.21),
    # Never stepped here, so it needs no open link or marker source.
    "hardware_interface": lambda: LUHardwareInterface(PARAMS, link=None, marker_source=None),
}


def _is_freed(reference: weakref.ref) -> bool:
    gc.collect()
    return reference() is None


@pytest.mark.parametrize("name", sorted(MAKERS))
def test_system_alone_is_freed(name):
    system = MAKERS[name]()
    reference = weakref.ref(system)
    del system
    assert _is_freed(reference)


@pytest.mark.parametrize("name", sorted(MAKERS))
def test_system_in_a_diagram_is_freed_with_it(name):
    builder = DiagramBuilder()
    system = builder.AddSystem(MAKERS[name]())
    system_ref = weakref.ref(system)
    diagram = builder.Build()
    diagram_ref = weakref.ref(diagram)
    del builder, system, diagram
    assert _is_freed(system_ref) and _is_freed(diagram_ref)


def test_weak_callback_calls_through_and_fails_clearly_once_freed():
    class Holder:
        def value(self, x, extra):
            return x + extra

    holder = Holder()
    call = weak_callback(holder.value, 10)
    assert call(1) == 11
    del holder
    gc.collect()
    with pytest.raises(RuntimeError, match="Holder.value called after its system was freed"):
        call(1)


def test_a_subclass_with_its_own_dict_is_the_leak_this_avoids():
    """The reason for ``__slots__ = ()``: a LeafSystem subclass that adds its own __dict__ is
    visited twice by the collector, so the port <-> system cycle pydrake makes is never freed."""

    class WithDict(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("u", 1)

    class WithoutDict(LeafSystem):
        __slots__ = ()

        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("u", 1)

    leaky, clean = WithDict(), WithoutDict()
    leaky_ref, clean_ref = weakref.ref(leaky), weakref.ref(clean)
    del leaky, clean
    assert _is_freed(clean_ref)
    # Documents the pydrake behaviour the fix works around; if a pydrake release fixes it,
    # this assertion fails and the comment in systems/lifetime.py can say so.
    assert not _is_freed(leaky_ref)


def test_every_leaf_system_of_the_package_declares_empty_slots():
    """A new system without ``__slots__ = ()`` would be immortal again (see systems/lifetime.py)."""
    import importlib
    import inspect
    import pkgutil

    import twosr_drake.systems as package

    systems = []
    for module_info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"{package.__name__}.{module_info.name}")
        systems += [
            cls
            for _, cls in inspect.getmembers(module, inspect.isclass)
            if issubclass(cls, LeafSystem) and cls.__module__ == module.__name__
        ]
    assert len(systems) >= len(MAKERS)
    assert [cls.__name__ for cls in systems if cls.__dict__.get("__slots__") != ()] == []
