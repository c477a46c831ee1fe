"""OverrideAfter: a 2-vector passed through, one entry replaced for good from an instant on."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from twosr_drake.systems.lifetime import weak_callback


class OverrideAfter(LeafSystem):
    """Passes a 2-vector through until ``at_s``, then entry ``index`` reads ``value`` for
    good: a thermistor frozen at a reading (on the sensor path), or a heater stuck at full
    power (value 1 on the duty path). Fault injection for the thermal monitor's checks
    (``twosr_drake.diagrams.thermal_fault_case``).

    Input port:
        u (2): the signal.
    Output port:
        y (2): the signal with the override (direct feedthrough).

    Args:
        index: the entry to override (0 or 1).
        value: what it reads from ``at_s`` on.
        at_s: the instant.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, index: int, value: float, at_s: float):
        super().__init__()
        if index not in (0, 1):
            raise ValueError(f"OverrideAfter: index: must be 0 or 1, got {index!r}")
        self._index, self._value, self._at_s = index, float(value), float(at_s)
        self._in = self.DeclareVectorInputPort("u", 2)
        self.DeclareVectorOutputPort("y", 2, weak_callback(self._calc))

    def _calc(self, context, output):
        y = self._in.Eval(context).copy()
        if context.get_time() >= self._at_s:
            y[self._index] = self._value
        output.SetFromVector(y)
