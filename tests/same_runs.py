"""The shipped scenarios' closed-loop runs as they were before the stepping changed, and the
check that a run still matches its recorded one (issue 18 item 8).

``same_runs.npz`` holds, per scenario simulated by the suite's end-to-end tests, the run
recorded on main at 8838dda, the commit before the stepping changed (the log at 20 Hz between
the control instants, the object's contact update 5 ms before each of them): termination, end time, smallest footprint clearance,
and at every control instant (multiples of ``control.control_period_s``) the configuration and
the object's pose. Since then the log samples the control instants only, the contact update
sits on them and the integrator takes steps of up to a control period, so a run changes within
the integrator's accuracy and by the contact update's 5 ms: the TOLERANCES below, set above
what the shipped runs measured (benchmarks/README.md, "Stepping"), bound that change.

grasp_ellipse's run is recorded after the stepping changed, since issue 18 item 4 changed it
by design: the bend into the grasp shape, rolled out with the closed loop's systems, backs
its approach off one step (tests/test_same_plans.py), so its traverse is another plan.

Rewrite the file when a change is meant to change the runs (the new runs become the record)
with tests/rewrite_pinned.py, which rewrites the pinned plans too:

    nice -n 10 .venv/bin/python -m tests.rewrite_pinned runs
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RECORD = Path(__file__).with_name("same_runs.npz")

TOLERANCES = {
    "robot_xy_m": 0.002,
    "robot_heading_rad": 0.035,
    "curvature_per_m": 1e-4,
    "object_xy_m": 0.002,
    "object_yaw_rad": 0.013,
    "min_clearance_m": 0.003,
}
"""Largest change allowed against the record, at every common control instant, about twice
what the shipped runs measured (benchmarks/README.md, "No forced steps"): robot 0.84 mm and
0.018 rad (grasp_ellipse, in transport: the pushed object steers the transport MPC),
curvature 6e-6 1/m, object 0.91 mm and 0.0065 rad, smallest clearance 2.3 mm (open_floor's
run now ends on the next control instant, half a period later and closer to a wall; the
others within 0.14 mm). The runs that push nothing (open_floor, the pockets) agree to 1e-6
(m, rad, 1/m)."""


def _grid_index(time_s: np.ndarray, period_s: float) -> np.ndarray:
    """Control-instant number of each sample, -1 for a sample off the control grid."""
    k = np.round(time_s / period_s)
    return np.where(np.abs(time_s - k * period_s) < 1e-6, k, -1).astype(int)


def record_run(name: str, log, period_s: float) -> dict:
    """The arrays of ``same_runs.npz`` of one run: ``log`` (a SimulationLog) of scenario
    ``name``, its samples on the control grid (``period_s``)."""
    on_grid = _grid_index(log.time, period_s) >= 0
    out = {
        f"{name}/time": log.time[on_grid],
        f"{name}/configuration": log.configuration[on_grid],
    }
    if "object_pose" in log.signals:
        out[f"{name}/object_pose"] = log.object_pose[on_grid]
    out[f"{name}/termination"] = np.array(log.termination)
    out[f"{name}/end_s"] = np.array(log.time[-1])
    out[f"{name}/min_clearance_m"] = np.array(log.min_clearance_m)
    return out


def assert_same_run(log, name: str, period_s: float) -> dict:
    """Assert that ``log`` (a SimulationLog of scenario ``name``) matches its recorded run
    within TOLERANCES; returns the measured largest changes (TOLERANCES keys)."""
    record = np.load(RECORD)
    assert str(record[f"{name}/termination"]) == log.termination, name
    assert abs(float(record[f"{name}/end_s"]) - log.time[-1]) <= period_s + 1e-9, name
    k_record = _grid_index(record[f"{name}/time"], period_s)
    k_log = _grid_index(log.time, period_s)
    common, i_record, i_log = np.intersect1d(k_record, k_log[k_log >= 0], return_indices=True)
    i_log = np.flatnonzero(k_log >= 0)[i_log]
    # every recorded instant but the last (the run may end one control period apart)
    assert len(common) >= len(k_record) - 1, name
    q_record, q_log = record[f"{name}/configuration"][i_record], log.configuration[i_log]
    change = {
        "robot_xy_m": float(np.hypot(*(q_record[:, :2] - q_log[:, :2]).T).max()),
        "robot_heading_rad": float(np.abs(q_record[:, 2] - q_log[:, 2]).max()),
        "curvature_per_m": float(np.abs(q_record[:, 3:] - q_log[:, 3:]).max()),
        "min_clearance_m": abs(float(record[f"{name}/min_clearance_m"]) - log.min_clearance_m),
    }
    if f"{name}/object_pose" in record.files:
        o_record, o_log = record[f"{name}/object_pose"][i_record], log.object_pose[i_log]
        change["object_xy_m"] = float(np.hypot(*(o_record[:, :2] - o_log[:, :2]).T).max())
        change["object_yaw_rad"] = float(np.abs(o_record[:, 2] - o_log[:, 2]).max())
    over = {key: value for key, value in change.items() if not value <= TOLERANCES[key]}
    assert not over, f"{name}: changed beyond TOLERANCES: {over}"
    # a touch stays a touch, a clear run stays clear
    assert (float(record[f"{name}/min_clearance_m"]) > 0.0) == (log.min_clearance_m > 0.0), name
    return change
