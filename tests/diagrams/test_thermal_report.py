"""The melt -> hold -> solidify cycle report."""

import math

from twosr_drake.diagrams.thermal_report import run_thermal_cycle
from twosr_drake.params import Params


def test_cycle_writes_the_plot_and_measures_both_transitions(tmp_path):
    params = Params()
    result = run_thermal_cycle(params, tmp_path / "out", hold_s=10.0)
    assert result.plot_path == tmp_path / "out" / "thermal_cycle.png"
    assert result.plot_path.stat().st_size > 20_000
    with open(result.plot_path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    # From room temperature: 45-63 s to flexible (in-robot, as the authors measured). The solidify
    # request comes while the thermostat holds the sensor just under 63 degC, so both
    # segments take about the in-robot flexible->rigid times.
    assert all(45.0 <= d <= 63.0 for d in result.melt_duration_s), result.melt_duration_s
    assert 45.0 - 3.0 <= result.solidify_duration_s[0] <= 58.0
    assert 69.0 - 3.0 <= result.solidify_duration_s[1] <= 79.0
    assert max(result.max_sensor_degC) < params.fsm.max_temperature_degC
    assert min(result.min_hold_liquid_fraction) >= params.thermal.flexible_liquid_fraction
    assert not any(math.isnan(d) for d in result.melt_duration_s + result.solidify_duration_s)
