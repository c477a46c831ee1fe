"""ParameterLayout: numeric dataclass fields as one vector and back."""

import numpy as np
import pytest

from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.params import ControlParams, ThermalParams


def test_vector_and_apply_round_trip_nested_and_list_fields():
    params = ThermalParams()
    layout = ParameterLayout.of(params, ["segments[1].latent_heat_J", "ambient_degC"])
    np.testing.assert_array_equal(layout.vector(params), [33.0, 20.0])
    changed = layout.apply(params, [30.0, 22.0])
    assert changed.segments[1].latent_heat_J == 30.0 and changed.ambient_degC == 22.0
    # the input is untouched and the untouched segment is shared, not copied
    assert params.segments[1].latent_heat_J == 33.0 and params.ambient_degC == 20.0
    assert changed.segments[0] is params.segments[0]
    control = ControlParams()
    weights = ParameterLayout.of(control, ["rigid_state_weights", "wheel_speed_margin"])
    assert weights.size == 6
    applied = weights.apply(control, np.arange(6.0))
    assert (
        applied.rigid_state_weights == [0.0, 1.0, 2.0, 3.0, 4.0]
        and applied.wheel_speed_margin == 5.0
    )
    np.testing.assert_array_equal(weights.vector(applied), np.arange(6.0))


def test_wrong_sizes_are_refused():
    layout = ParameterLayout.of(ControlParams(), ["rigid_state_weights"])
    with pytest.raises(ValueError, match="needs 5 values"):
        layout.apply(ControlParams(), [1.0])
    with pytest.raises(ValueError, match="rigid_state_weights: needs 5 numbers"):
        layout.vector(ControlParams(rigid_state_weights=[1.0, 2.0]))
