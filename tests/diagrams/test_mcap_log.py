"""run.mcap: a run's log in MCAP with Foxglove schemas, read back with the mcap reader."""

import json
import math

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from twosr_drake.cli import EXIT_BAD_INPUT, EXIT_OK, main
from twosr_drake.diagrams.mcap_log import LAYOUT_PATH, TOPICS, fault_events, write_mcap
from twosr_drake.diagrams.simulation import SimulationLog
from twosr_drake.errors import ConfigError
from twosr_drake.geometry import robot_geometry
from twosr_drake.hardware_interface.safety import HardwareFault
from twosr_drake.scenario import Goal, Scenario
from twosr_drake.stiffness import FsmState
from twosr_drake.yaml_io import dump_typed

PER_SAMPLE = (
    "/robot/pose",
    "/robot/configuration",
    "/robot/footprint",
    "/thermal/temperatures",
    "/stiffness",
    "/wheels",
)


def _log(t0=0.0, hardware=False):
    """A run that drives, turns and bends, pushes the object, whose segment 2 faults at
    1.0 s and, on the robot, whose interface latches LINK_LOST at 1.5 s."""
    t = t0 + np.arange(41) * 0.05
    q = np.column_stack([0.02 * t, 0.01 * np.sin(t), 0.3 * t, 5.0 * t, -4.0 * t])
    fsm = np.zeros((len(t), 2))
    fsm[t >= t0 + 1.0 - 1e-9, 1] = FsmState.FAULT
    signals = {
        "configuration": q,
        "believed_stiffness": np.column_stack([t > t0 + 0.5, 0 * t]),
        "sensor_temperature": np.column_stack([25 + t, 26 + t]),
        "heater_duty": np.column_stack([0 * t + 0.5, 0 * t]),
        "stiffness_request": np.zeros((len(t), 2)),
        "fsm_state": fsm,
        "wheel_velocities": np.column_stack([t, -t, 2 * t, -2 * t]),
        "object_pose": np.column_stack([-0.3 + 0.01 * t, 0.3 + 0 * t, 0.2 + 0.1 * t]),
    }
    if hardware:
        del signals["object_pose"]  # the bench runs below have no object
        signals["hardware_fault"] = (t >= t0 + 1.5 - 1e-9)[:, None] * float(HardwareFault.LINK_LOST)
    else:
        signals["stiffness"] = signals["believed_stiffness"].astype(float)
        signals["alloy_temperature"] = signals["sensor_temperature"] + 1.0
    return SimulationLog(
        time=t,
        signals=signals,
        termination="time_budget",
        wall_time_s=2.0,
        scenario_name="synthetic",
    )


def _read(path):
    """topic -> (schema name, message encoding, [(log_time ns, publish_time ns, decoded)])."""
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = DecoderFactory().decoder_for("protobuf", schema)(message.data)
            entry = topics.setdefault(channel.topic, (schema.name, channel.message_encoding, []))
            entry[2].append((message.log_time, message.publish_time, decoded))
        summary = reader.get_summary()
    return topics, summary


def _yaw(orientation) -> float:
    return 2.0 * math.atan2(orientation.z, orientation.w)


def test_every_topic_with_its_schema_count_time_and_values(tmp_path, drawn_scenario):
    log, scenario = _log(t0=3.0), drawn_scenario
    waypoints = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.1, 0.2, 5.0, -5.0]])
    path = write_mcap(log, scenario, tmp_path / "run.mcap", waypoints=waypoints)
    topics, summary = _read(path)
    assert set(topics) == set(TOPICS)
    n = len(log.time)
    for topic in PER_SAMPLE + ("/object/pose",):
        if topic != "/robot/footprint":
            assert len(topics[topic][2]) == n, topic
    # The footprint and the object's outline at the animation's 10 Hz: every other 20 Hz
    # sample, from the first to the last (41 samples, 2 s).
    assert scenario.params.animation.frames_per_second == 10.0
    for topic in ("/robot/footprint", "/object/outline"):
        assert [t for t, _, _ in topics[topic][2]] == [round(t * 1e9) for t in log.time[::2]]
    for topic in ("/obstacles", "/goal", "/plan/waypoints"):
        assert len(topics[topic][2]) == 1, topic
    assert topics["/robot/pose"][0] == "foxglove.PoseInFrame"
    assert topics["/robot/footprint"][0] == "foxglove.SceneUpdate"
    assert topics["/wheels"][0] == "foxglove.JointStates"
    assert topics["/faults"][0] == "foxglove.Log"
    assert topics["/robot/configuration"][:2] == ("twosr.Configuration", "json")
    # Timestamps in the run's own time: the log's first and last sample, in ns.
    stats = summary.statistics
    assert stats.message_start_time == round(log.time[0] * 1e9)
    assert stats.message_end_time == round(log.time[-1] * 1e9)
    k = 18
    log_time, publish_time, pose = topics["/robot/pose"][2][k]
    assert log_time == publish_time == round(log.time[k] * 1e9)
    assert pose.frame_id == "world"
    assert pose.timestamp.ToNanoseconds() == log_time
    q = log.configuration[k]
    assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(tuple(q[:2]), abs=1e-12)
    assert _yaw(pose.pose.orientation) == pytest.approx(q[2], abs=1e-12)
    assert list(topics["/robot/configuration"][2][k][2].values()) == pytest.approx(list(q))
    obj = topics["/object/pose"][2][k][2].pose
    assert (obj.position.x, obj.position.y, _yaw(obj.orientation)) == pytest.approx(
        tuple(log.object_pose[k]), abs=1e-12
    )
    wheels = topics["/wheels"][2][k][2]
    assert [j.velocity for j in wheels.joints] == pytest.approx(list(log.wheel_velocities[k]))
    temperatures = topics["/thermal/temperatures"][2][k][2]
    assert temperatures["alloy_degC"] == pytest.approx(list(log.alloy_temperature[k]))
    # The footprint: both LU squares at their corners; segment 1 is flexible after 0.5 s and
    # drawn in the soft colour, segment 2 in the rigid one.
    robot_entity = topics["/robot/footprint"][2][k // 2][2].entities[0]  # sample k, drawn
    corners = robot_geometry(q, scenario.params.robot).lu_corners
    drawn = []
    for line in robot_entity.lines:  # each line's points placed by its pose into the world
        yaw, position = _yaw(line.pose.orientation), line.pose.position
        c, s = math.cos(yaw), math.sin(yaw)
        drawn.append(
            np.array(
                [
                    [position.x + c * p.x - s * p.y, position.y + s * p.x + c * p.y]
                    for p in line.points
                ]
            )
        )
    for square in corners:
        assert any(d.shape == square.shape and np.allclose(d, square, atol=1e-12) for d in drawn)
    view = scenario.params.animation
    bands = [
        line
        for line in robot_entity.lines
        if line.thickness == pytest.approx(scenario.params.robot.bridge_width_m)
    ]
    colours = [[line.color.r, line.color.g, line.color.b, line.color.a] for line in bands]
    assert pytest.approx(view.soft_rgba) in colours and pytest.approx(view.rigid_rgba) in colours
    # Each segment's band runs along its arc, from {B} (s = 0) to its end (s = L).
    from twosr_drake.geometry import segment_point

    for segment, colour in ((1, view.soft_rgba), (2, view.rigid_rgba)):
        # (the two-point bands are the rigid connectors)
        (band,) = [
            line
            for line in bands
            if len(line.points) > 2
            and [line.color.r, line.color.g, line.color.b, line.color.a] == pytest.approx(colour)
        ]
        points = np.array([[p.x, p.y] for p in band.points])
        ends = segment_point(
            q,
            segment,
            np.array([0.0, scenario.params.robot.segment_length_m]),
            scenario.params.robot,
        )
        assert {tuple(np.round(points[0], 12)), tuple(np.round(points[-1], 12))} == {
            tuple(np.round(e, 12)) for e in ends
        }
    # The FSM fault of segment 2 at 1.0 s, once.
    ((fault_time, _, fault),) = topics["/faults"][2]
    assert fault_time == round((3.0 + 1.0) * 1e9) and "segment 2" in fault.message
    plan = topics["/plan/waypoints"][2][0][2].entities[0]
    np.testing.assert_allclose([json.loads(m.value) for m in plan.metadata], waypoints, atol=1e-6)


def test_a_hardware_fault_is_logged_when_the_interface_latched_it():
    events = fault_events(_log(hardware=True), "LINK_LOST: no temperature from segment 1")
    assert events == [
        (pytest.approx(1.0), "stiffness_fsm", "segment 2: FSM FAULT"),
        (pytest.approx(1.5), "hardware_interface", "LINK_LOST: no temperature from segment 1"),
    ]


def _hardware_run_folder(folder, log, scenario, outcome):
    """A folder as `twosr run` leaves it: scenario.yaml, log.csv, run.yaml."""
    folder.mkdir()
    (folder / "scenario.yaml").write_text(dump_typed(scenario))
    names = sorted(log.signals)
    header = ["time"] + [
        f"{name}[{i}]" for name in names for i in range(log.signals[name].shape[1])
    ]
    rows = [",".join(header)]
    for k, t in enumerate(log.time):
        rows.append(
            ",".join(
                [repr(float(t))] + [repr(float(v)) for name in names for v in log.signals[name][k]]
            )
        )
    (folder / "log.csv").write_text("\n".join(rows) + "\n")
    (folder / "run.yaml").write_text(
        yaml.safe_dump(
            {"outcome": outcome, "exit_status": 4, "files": ["scenario.yaml", "log.csv"]}
        )
    )


def test_export_converts_a_hardware_run_folder(tmp_path, capsys):
    log, scenario = (
        _log(hardware=True),
        Scenario(goal=Goal(configuration=[0.1, 0.1, 0.2, 5.0, -5.0])),
    )
    folder = tmp_path / "bench"
    _hardware_run_folder(folder, log, scenario, "hardware_fault (LINK_LOST: no temperature)")
    assert main(["export", str(folder), "--mcap"]) == EXIT_OK
    printed = capsys.readouterr().out
    assert str(folder / "run.mcap") in printed and str(LAYOUT_PATH) in printed
    topics, summary = _read(folder / "run.mcap")
    assert summary.statistics.message_end_time == round(log.time[-1] * 1e9)
    assert len(topics["/robot/pose"][2]) == len(log.time)
    assert [(t, m.message) for t, _, m in topics["/faults"][2]] == [
        (round(1.0 * 1e9), "segment 2: FSM FAULT"),
        (round(1.5 * 1e9), "LINK_LOST: no temperature"),
    ]
    # Still the run's own folder: run.yaml lists the new file, so the next run may clean it.
    assert "run.mcap" in yaml.safe_load((folder / "run.yaml").read_text())["files"]


def test_export_of_a_folder_that_is_no_run_is_bad_input(tmp_path, capsys):
    assert main(["export", str(tmp_path), "--mcap"]) == EXIT_BAD_INPUT
    assert "scenario.yaml" in capsys.readouterr().err


def test_the_layout_ships_and_names_only_topics_that_are_written():
    layout = json.loads(LAYOUT_PATH.read_text())
    named = set()
    for config in layout["configById"].values():
        named |= set(config.get("topics", {}))
        named |= {p["value"].split(".")[0] for p in config.get("paths", [])}
        if "topicToRender" in config:
            named.add(config["topicToRender"])
    assert named and named <= set(TOPICS)


def test_without_the_mcap_packages_the_run_warns_and_writes_the_rest(
    tmp_path, monkeypatch, caplog, drawn_scenario
):
    import importlib.util

    from twosr_drake.diagrams import mcap_log

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "mcap_protobuf" else real(name, *a),
    )
    with caplog.at_level("WARNING", logger="twosr"):
        assert mcap_log.write_run_mcap(_log(), drawn_scenario, tmp_path) == []
    assert "mcap_protobuf" in caplog.text and not (tmp_path / "run.mcap").exists()
    monkeypatch.undo()
    assert mcap_log.write_run_mcap(_log(), drawn_scenario, tmp_path) == [tmp_path / "run.mcap"]


def test_export_converts_a_simulated_run_folder(tmp_path):
    log, scenario = _log(), Scenario(goal=Goal(configuration=[0.1, 0.1, 0.2, 5.0, -5.0]))
    del log.signals["object_pose"]  # no object in this scenario
    folder = tmp_path / "sim"
    folder.mkdir()
    (folder / "scenario.yaml").write_text(dump_typed(scenario))
    log.save(folder / "log.npz")
    assert main(["export", str(folder), "--mcap"]) == EXIT_OK
    topics, summary = _read(folder / "run.mcap")
    assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (
        0,
        round(log.time[-1] * 1e9),
    )
    _, _, pose = topics["/robot/pose"][2][-1]
    assert pose.pose.position.x == pytest.approx(log.configuration[-1, 0], abs=1e-12)
    assert topics["/thermal/temperatures"][2][-1][2]["alloy_degC"] == pytest.approx(
        list(log.alloy_temperature[-1])
    )


def test_export_draws_the_waypoints_the_run_recorded_without_planning(
    tmp_path, monkeypatch, caplog, capsys, drawn_scenario
):
    """A run that followed a plan leaves its waypoints (waypoints.csv, bit for bit); export
    draws those, and a folder without them gets none and a warning: it plans nothing."""
    from twosr_drake import planning, run_plan
    from twosr_drake.diagrams import mcap_log

    log = _log()
    waypoints = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.1, 0.2, 5.0, -1.0 / 3.0]])
    folder = tmp_path / "run"
    folder.mkdir()
    files = mcap_log.write_run_mcap(log, drawn_scenario, folder, waypoints=waypoints)
    assert files == [folder / mcap_log.WAYPOINTS_NAME, folder / "run.mcap"]
    np.testing.assert_array_equal(mcap_log.read_waypoints(folder), waypoints)
    (folder / "run.mcap").unlink()
    (folder / "scenario.yaml").write_text(dump_typed(drawn_scenario))
    log.save(folder / "log.npz")

    def no_planning(*args, **kwargs):
        raise AssertionError("export planned the scenario")

    monkeypatch.setattr(planning, "plan_vmmp", no_planning)
    monkeypatch.setattr(run_plan, "plan_scenario", no_planning)
    assert main(["export", str(folder), "--mcap"]) == EXIT_OK
    topics, _ = _read(folder / "run.mcap")
    plan = topics["/plan/waypoints"][2][0][2].entities[0]
    np.testing.assert_allclose([json.loads(m.value) for m in plan.metadata], waypoints, atol=1e-6)

    (folder / mcap_log.WAYPOINTS_NAME).unlink()
    monkeypatch.setattr(mcap_log, "write_mcap", lambda *a, waypoints=None, **k: waypoints)
    with caplog.at_level("WARNING", logger="twosr"):
        assert mcap_log.export_run_folder(folder) is None
    # the twosr logger writes to stderr once the CLI has set it up (main above)
    assert "no waypoints.csv" in caplog.text + capsys.readouterr().err


def test_a_waypoints_file_that_is_no_table_is_bad_input(tmp_path):
    from twosr_drake.diagrams import mcap_log

    (tmp_path / mcap_log.WAYPOINTS_NAME).write_text("# x_m,y_m\n0.0,0.1\n")
    with pytest.raises(ConfigError) as info:
        mcap_log.read_waypoints(tmp_path)
    assert info.value.field == "waypoints.csv" and "5 finite numbers" in str(info.value)
