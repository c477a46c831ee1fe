"""A run as ``run.mcap``: its SimulationLog in MCAP with Foxglove schemas, for Foxglove.

Written after the run from the log (nothing is added inside the simulation loop), by
``twosr simulate``, ``twosr run`` (diagrams/report.write_report) and ``twosr export RUN_DIR
--mcap`` (``export_run_folder``, from a run folder's log.npz or log.csv). Every message is
stamped with the run's own time (log_time = publish_time = the sample's time in ns from the
run's start, simulated or, on the robot, wall-clock time of the run).

Topics (``TOPICS``): geometry in Foxglove's protobuf schemas (``foxglove.PoseInFrame``,
``foxglove.SceneUpdate``, ``foxglove.JointStates``, ``foxglove.Log``) for the 3D, Plot and
Log panels, every shape in the ``world`` frame (x, y on the floor, z up); the numeric signals
Foxglove has no schema for as JSON with a JSON schema (``twosr.*``), whose fields the Plot
panel reads by name. The layout ``foxglove_layout.json`` (package data beside this module,
``LAYOUT_PATH``) arranges them: import it in Foxglove (Layouts, Import from file).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from twosr_drake.geometry import footprint_polygon, robot_geometry, wheel_rectangles_local

MCAP_NAME = "run.mcap"
"""The file every run writes into its folder."""

WAYPOINTS_NAME = "waypoints.csv"
"""The VMMP waypoints a run followed, in its folder beside run.mcap: one row each (columns
WAYPOINT_COLUMNS, 17 significant digits, so they read back bit for bit). ``twosr export``
draws them from here instead of planning the scenario again, which gives the run's plan only
while the planner is unchanged."""

WAYPOINT_COLUMNS = ("x_m", "y_m", "theta_rad", "kappa1_per_m", "kappa2_per_m")
"""The columns of WAYPOINTS_NAME: a waypoint's configuration [x, y, theta, kappa1, kappa2]."""

LAYOUT_PATH = Path(__file__).with_name("foxglove_layout.json")
"""The Foxglove layout shipped with the package, arranged for the topics below."""

FRAME = "world"
"""The frame of every pose and shape."""

TOPICS = {
    "/robot/pose": "foxglove.PoseInFrame: the body frame {B} (x, y, heading theta)",
    "/robot/configuration": "twosr.Configuration (JSON): q = x, y, theta, kappa1, kappa2",
    "/robot/footprint": "foxglove.SceneUpdate: LU squares, wheels and both bridge segments, "
    "each segment coloured by its stiffness (physical; on the robot the "
    "FSM's belief), at animation.frames_per_second (footprint_samples)",
    "/obstacles": "foxglove.SceneUpdate (once): obstacles and the workspace boundary",
    "/goal": "foxglove.SceneUpdate (once): the goal footprint, when the goal is a configuration",
    "/plan/waypoints": "foxglove.SceneUpdate (once): the VMMP waypoints' path of {B} and "
    "footprints (configurations in the metadata), a grasp task's transport "
    "reference",
    "/thermal/temperatures": "twosr.Temperatures (JSON): sensor (and, simulated, alloy) "
    "temperatures in degC, heater duties",
    "/stiffness": "twosr.Stiffness (JSON): physical (simulated), believed, requested and FSM state",
    "/wheels": "foxglove.JointStates: the four wheel speeds (rad/s)",
    "/object/pose": "foxglove.PoseInFrame: the manipulandum (runs with one that moves it)",
    "/object/outline": "foxglove.SceneUpdate: the manipulandum's outline at its pose, at the "
    "footprint's rate",
    "/faults": "foxglove.Log: FSM faults of a segment and the hardware interface's latched fault",
}
"""Every topic ``write_mcap`` may write, with its schema and what it holds."""

_NS_PER_S = 1_000_000_000


def _ns(t_s: float) -> int:
    return int(round(t_s * _NS_PER_S))


def _json_schema(title: str, properties: dict) -> bytes:
    return json.dumps({"title": title, "type": "object", "properties": properties}).encode()


_NUMBER = {"type": "number"}


def _numbers(count: int) -> dict:
    return {"type": "array", "items": _NUMBER, "minItems": count, "maxItems": count}


_JSON_SCHEMAS = {
    "twosr.Configuration": {
        "x_m": _NUMBER,
        "y_m": _NUMBER,
        "theta_rad": _NUMBER,
        "kappa1_per_m": _NUMBER,
        "kappa2_per_m": _NUMBER,
    },
    "twosr.Temperatures": {
        "sensor_degC": _numbers(2),
        "alloy_degC": _numbers(2),
        "heater_duty": _numbers(2),
    },
    "twosr.Stiffness": {
        "physical": _numbers(2),
        "believed": _numbers(2),
        "request": _numbers(2),
        "fsm_state": _numbers(2),
    },
}


class _Writer:
    """An mcap Writer with one channel per topic, registered on first use."""

    def __init__(self, stream):
        from mcap.writer import Writer

        self._writer = Writer(stream)
        self._writer.start(profile="", library="twosr_drake")
        self._channels: dict[str, int] = {}

    def _channel(self, topic: str, schema: str, encoding: str, data: bytes, message_encoding: str):
        if topic not in self._channels:
            schema_id = self._writer.register_schema(name=schema, encoding=encoding, data=data)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=message_encoding, schema_id=schema_id
            )
        return self._channels[topic]

    def proto_channel(self, topic: str, message_class) -> int:
        """The topic's channel of a protobuf message class (registered when new)."""
        from mcap_protobuf.schema import build_file_descriptor_set

        if topic in self._channels:
            return self._channels[topic]
        return self._channel(
            topic,
            message_class.DESCRIPTOR.full_name,
            "protobuf",
            build_file_descriptor_set(message_class).SerializeToString(),
            "protobuf",
        )

    def proto(self, topic: str, message, t_s: float) -> None:
        channel = self.proto_channel(topic, type(message))
        self._writer.add_message(
            channel_id=channel,
            log_time=_ns(t_s),
            publish_time=_ns(t_s),
            data=message.SerializeToString(),
        )

    def json(self, topic: str, schema: str, values: dict, t_s: float) -> None:
        channel = self._channel(
            topic, schema, "jsonschema", _json_schema(schema, _JSON_SCHEMAS[schema]), "json"
        )
        self._writer.add_message(
            channel_id=channel,
            log_time=_ns(t_s),
            publish_time=_ns(t_s),
            data=json.dumps(values).encode(),
        )

    def metadata(self, name: str, data: dict) -> None:
        self._writer.add_metadata(name, data)

    def finish(self) -> None:
        self._writer.finish()


def _timestamp(message_timestamp, t_s: float) -> None:
    message_timestamp.FromNanoseconds(_ns(t_s))


def _pose_in_frame(x: float, y: float, yaw: float, t_s: float):
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame

    message = PoseInFrame(frame_id=FRAME)
    _timestamp(message.timestamp, t_s)
    _set_pose(message.pose, x, y, yaw)
    return message


def _set_pose(pose, x: float, y: float, yaw: float, z: float = 0.0) -> None:
    pose.position.x, pose.position.y, pose.position.z = float(x), float(y), z
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def _line(entity, points_xy, rgba, *, loop: bool, z: float, thickness_m: float | None = None):
    """A line of points (n, 2) at height z into a SceneEntity: a closed loop or a strip; drawn
    thickness_m wide in the world when given, else one pixel."""
    from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive

    line = entity.lines.add()
    line.type = LinePrimitive.LINE_LOOP if loop else LinePrimitive.LINE_STRIP
    line.pose.orientation.w = 1.0
    if thickness_m is None:
        line.thickness, line.scale_invariant = 1.0, True
    else:
        line.thickness = thickness_m
    for x, y in np.asarray(points_xy, dtype=float).tolist():
        line.points.add(x=x, y=y, z=z)
    line.color.r, line.color.g, line.color.b, line.color.a = (float(v) for v in rgba)


def _entity(update, entity_id: str, t_s: float):
    entity = update.entities.add()
    entity.frame_id, entity.id = FRAME, entity_id
    _timestamp(entity.timestamp, t_s)
    return entity


def _fill(entity, polygon, rgba, z: float) -> None:
    """A filled polygon: shapely's constrained Delaunay triangles as a triangle list."""
    import shapely

    triangles = entity.triangles.add()
    triangles.pose.orientation.w = 1.0
    for tri in shapely.constrained_delaunay_triangles(polygon).geoms:
        for x, y in np.asarray(tri.exterior.coords)[:3]:
            p = triangles.points.add()
            p.x, p.y, p.z = float(x), float(y), z
    triangles.color.r, triangles.color.g, triangles.color.b, triangles.color.a = (
        float(v) for v in rgba
    )


class _RobotDrawing:
    """The robot as SceneEntity lines: each LU's square and wheels drawn once in the LU's own
    frame and placed by the line's pose, each bridge segment a band of the bridge's width in
    its stiffness colour (the animation's colours) through the arc points robot_geometry
    computes, the rigid connectors from the segment ends to their LUs."""

    def __init__(self, robot, view):
        from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity

        self._robot, self._view = robot, view
        # robot_geometry's centreline: C1 (run into the LU), segment 1's arc from E1 to {B}
        # in ``arc_samples`` points, segment 2's from just after {B} to E2, C2.
        self._samples = view.links_per_segment + 1
        half = robot.lu_side_m / 2.0
        square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * half
        wheels = wheel_rectangles_local(robot)
        self._lu_lines = []
        for j in (0, 1):
            template = SceneEntity()
            _line(template, square, view.lu_rgba, loop=True, z=0.0)
            for corners in wheels[2 * j : 2 * j + 2]:
                _line(template, corners, view.wheel_rgba, loop=True, z=0.0)
            self._lu_lines.append(list(template.lines))

    def add(self, update, q, flexible, t_s: float) -> None:
        robot, view, m = self._robot, self._view, self._samples
        geometry = robot_geometry(q, robot, arc_samples=m)
        entity = _entity(update, "robot", t_s)
        z = view.body_height_m
        for lines, lu in zip(self._lu_lines, geometry.lu_poses):
            for template in lines:
                line = entity.lines.add()
                line.CopyFrom(template)
                _set_pose(line.pose, lu.center[0], lu.center[1], lu.theta, z)
        arcs = (geometry.centerline[1 : 1 + m], geometry.centerline[m : 2 * m])
        for j in (0, 1):
            colour = view.soft_rgba if flexible[j] else view.rigid_rgba
            _line(entity, arcs[j], colour, loop=False, z=z, thickness_m=robot.bridge_width_m)
            # The connector from the segment's end to its LU is rigid whatever the segment is.
            _line(
                entity,
                [geometry.segment_ends[j], geometry.connector_ends[j]],
                view.rigid_rgba,
                loop=False,
                z=z,
                thickness_m=robot.bridge_width_m,
            )


def _static_scene(writer: _Writer, scenario, t_s: float, waypoints, transport_xy) -> None:
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    view = scenario.params.animation
    update = SceneUpdate()
    for i, polygon in enumerate(scenario.obstacle_polygons()):
        entity = _entity(update, f"obstacle_{i}", t_s)
        _fill(entity, polygon, view.obstacle_rgba, 0.0)
        _line(entity, np.asarray(polygon.exterior.coords), view.obstacle_rgba, loop=False, z=0.0)
    ws = scenario.workspace
    _line(
        _entity(update, "workspace", t_s),
        [(ws.x_min, ws.y_min), (ws.x_max, ws.y_min), (ws.x_max, ws.y_max), (ws.x_min, ws.y_max)],
        view.workspace_rgba,
        loop=True,
        z=0.0,
    )
    writer.proto("/obstacles", update, t_s)
    robot = scenario.params.robot
    if scenario.goal.configuration is not None:
        update = SceneUpdate()
        outline = footprint_polygon(scenario.goal.configuration, robot).exterior.coords
        _line(_entity(update, "goal", t_s), outline, view.goal_rgba, loop=False, z=0.0)
        writer.proto("/goal", update, t_s)
    if waypoints is not None or transport_xy is not None:
        update = SceneUpdate()
        if waypoints is not None:
            entity = _entity(update, "waypoints", t_s)
            _line(entity, waypoints[:, :2], view.plan_rgba, loop=False, z=0.0)
            for k, q in enumerate(waypoints):
                _line(
                    entity,
                    footprint_polygon(q, robot).exterior.coords,
                    view.plan_rgba,
                    loop=False,
                    z=0.0,
                )
                item = entity.metadata.add()
                item.key, item.value = f"waypoint {k}", json.dumps([round(float(v), 6) for v in q])
        if transport_xy is not None:
            _line(
                _entity(update, "transport_reference", t_s),
                transport_xy,
                view.plan_rgba,
                loop=False,
                z=0.0,
            )
        writer.proto("/plan/waypoints", update, t_s)


class _ObjectDrawing:
    """The manipulandum: its pose, and its outline drawn once in its own frame and placed by
    the line's pose."""

    def __init__(self, scenario):
        from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity

        template = SceneEntity()
        _line(
            template,
            scenario.manipulandum.outline,
            scenario.params.animation.manipulandum_rgba,
            loop=True,
            z=0.0,
        )
        (self._outline,) = template.lines

    def add(
        self, writer: _Writer, pose: tuple[float, float, float], t_s: float, outline: bool
    ) -> None:
        """The pose and, when ``outline``, the outline placed at it."""
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

        writer.proto("/object/pose", _pose_in_frame(*pose, t_s), t_s)
        if not outline:
            return
        update = SceneUpdate()
        line = _entity(update, "object", t_s).lines.add()
        line.CopyFrom(self._outline)
        _set_pose(line.pose, *pose)
        writer.proto("/object/outline", update, t_s)


def _stiffness_shown(log) -> np.ndarray:
    """Per sample and segment, flexible: the physical phase in simulation, else the belief."""
    signal = log.signals["stiffness"] if "stiffness" in log.signals else log.believed_stiffness
    return np.asarray(signal) > 0.5


def _rows(log, name: str):
    """The signal's rows as lists, or None per sample when the log has no such signal."""
    if name not in log.signals:
        return [None] * len(log.time)
    return np.asarray(log.signals[name], dtype=float).tolist()


def fault_events(log, fault: str = "") -> list[tuple[float, str, str]]:
    """(time s, source, message) of every fault of the run, in time order: each entry of a
    segment's stiffness FSM into FAULT (``fsm_state``) and the hardware interface's latched
    fault (``hardware_fault``, its reason from ``fault`` "NAME: reason"); a hardware fault
    whose time the log does not hold (an older log.csv) is placed at the log's end."""
    from twosr_drake.stiffness import FsmState

    events = []
    if "fsm_state" in log.signals:
        state = np.asarray(log.fsm_state)
        for j in (0, 1):
            faulted = state[:, j] == FsmState.FAULT
            for k in np.flatnonzero(faulted & ~np.r_[False, faulted[:-1]]):
                events.append((float(log.time[k]), "stiffness_fsm", f"segment {j + 1}: FSM FAULT"))
    if "hardware_fault" in log.signals:
        from twosr_drake.hardware_interface.safety import HardwareFault

        codes = np.asarray(log.hardware_fault)[:, 0]
        latched = np.flatnonzero(codes != HardwareFault.NONE)
        if len(latched):
            k = latched[0]
            name = HardwareFault(int(codes[k])).name
            text = fault if fault.startswith(name) else name
            events.append((float(log.time[k]), "hardware_interface", text))
    elif fault:
        events.append(
            (
                float(log.time[-1]) if len(log.time) else 0.0,
                "hardware_interface",
                f"{fault} (latched before the end; this log holds no fault times)",
            )
        )
    return sorted(events)


def footprint_samples(time_s, frames_per_second: float) -> np.ndarray:
    """Which samples get a /robot/footprint (and /object/outline): the first, then each one at least a frame
    (1 / frames_per_second, the animation's and the live view's rate) after the last drawn,
    and the last. Drawing the robot costs most of the file's time (its geometry per sample),
    and the 3D view needs no more frames than the animation does."""
    time_s = np.asarray(time_s, dtype=float)
    keep = np.zeros(len(time_s), dtype=bool)
    if not len(time_s):
        return keep
    # The slack keeps a sample that lands on the frame despite rounding of the log's times.
    frame_s, slack_s = 1.0 / frames_per_second, 1e-9
    last = time_s[0]
    keep[0] = keep[-1] = True
    for k in range(1, len(time_s)):
        if time_s[k] >= last + frame_s - slack_s:
            keep[k], last = True, time_s[k]
    return keep


def write_mcap(log, scenario, path: str | Path, *, waypoints=None, fault: str = "") -> Path:
    """Write the run's log as MCAP (``TOPICS``) to path.

    Args:
        log: the run's SimulationLog (simulated, or read back from a hardware run's log.csv).
        scenario: the scenario that was run (obstacles, goal, object, params).
        path: the .mcap file to write.
        waypoints: the VMMP plan's waypoints (w, 5) the run followed, for /plan/waypoints.
        fault: a hardware run's latched fault, "NAME: reason" ("" for none).
    """
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    time = np.asarray(log.time, dtype=float)
    q = np.asarray(log.configuration, dtype=float)
    robot, view = scenario.params.robot, scenario.params.animation
    flexible = _stiffness_shown(log)
    transport_xy = None
    if scenario.transport is not None:
        from twosr_drake.task import reference_path

        transport_xy = reference_path(scenario).points[:, :2]
    waypoints = None if waypoints is None else np.asarray(waypoints, dtype=float)
    sensor, alloy, duty = (
        _rows(log, n) for n in ("sensor_temperature", "alloy_temperature", "heater_duty")
    )
    physical, believed, request, state = (
        _rows(log, n) for n in ("stiffness", "believed_stiffness", "stiffness_request", "fsm_state")
    )
    wheels = np.asarray(log.wheel_velocities, dtype=float)
    objects = None
    if "object_pose" in log.signals and scenario.manipulandum is not None:
        objects = np.asarray(log.object_pose, dtype=float)
    drawing = _RobotDrawing(robot, view)
    drawn = footprint_samples(time, view.frames_per_second)
    object_drawing = None if objects is None else _ObjectDrawing(scenario)
    with open(path, "wb") as stream:
        writer = _Writer(stream)
        writer.metadata(
            "twosr",
            {
                "scenario": log.scenario_name,
                "termination": log.termination,
                "wall_time_s": repr(float(log.wall_time_s)),
            },
        )
        # A Log panel finds /faults in every run, with or without a fault.
        writer.proto_channel("/faults", Log)
        if len(time):
            _static_scene(writer, scenario, time[0], waypoints, transport_xy)
        for k, t in enumerate(time):
            writer.proto("/robot/pose", _pose_in_frame(q[k, 0], q[k, 1], q[k, 2], t), t)
            writer.json(
                "/robot/configuration",
                "twosr.Configuration",
                dict(
                    zip(("x_m", "y_m", "theta_rad", "kappa1_per_m", "kappa2_per_m"), q[k].tolist())
                ),
                t,
            )
            if drawn[k]:
                update = SceneUpdate()
                drawing.add(update, q[k], flexible[k], t)
                writer.proto("/robot/footprint", update, t)
            writer.json(
                "/thermal/temperatures",
                "twosr.Temperatures",
                {
                    key: value
                    for key, value in (
                        ("sensor_degC", sensor[k]),
                        ("alloy_degC", alloy[k]),
                        ("heater_duty", duty[k]),
                    )
                    if value is not None
                },
                t,
            )
            writer.json(
                "/stiffness",
                "twosr.Stiffness",
                {
                    key: value
                    for key, value in (
                        ("physical", physical[k]),
                        ("believed", believed[k]),
                        ("request", request[k]),
                        ("fsm_state", state[k]),
                    )
                    if value is not None
                },
                t,
            )
            joints = JointStates()
            _timestamp(joints.timestamp, t)
            for name, speed in zip(("head_w1", "head_w2", "tail_w1", "tail_w2"), wheels[k]):
                joints.joints.add(name=name, velocity=float(speed))
            writer.proto("/wheels", joints, t)
            if objects is not None and object_drawing is not None:
                object_drawing.add(writer, objects[k], t, outline=drawn[k])
        for t, source, text in fault_events(log, fault):
            message = Log(level=Log.ERROR, message=text, name=source)
            _timestamp(message.timestamp, t)
            writer.proto("/faults", message, t)
        writer.finish()
    return path


MCAP_PACKAGES = ("mcap", "mcap_protobuf", "foxglove_schemas_protobuf")
"""The modules run.mcap needs (pyproject's mcap, mcap-protobuf-support, foxglove-schemas-protobuf)."""


def write_run_mcap(
    log, scenario, out_dir: str | Path, *, waypoints=None, fault: str = ""
) -> list[Path]:
    """``[out_dir/waypoints.csv]`` (a run that followed a VMMP plan: ``write_waypoints``) and
    ``out_dir/run.mcap`` written by ``write_mcap``; run.mcap left out, with one warning naming
    the missing package, when an environment lacks the MCAP packages (installed before they
    were dependencies, or with --no-deps), so the run's other outputs are still written (and
    ``twosr export`` can write run.mcap later from them)."""
    import importlib.util
    import logging

    files = [] if waypoints is None else [write_waypoints(waypoints, out_dir)]
    missing = [name for name in MCAP_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        logging.getLogger("twosr").warning(
            f"run.mcap not written: the Python package(s) {', '.join(missing)} are not installed "
            "(pip install the package again to get its dependencies)"
        )
        return files
    path = write_mcap(log, scenario, Path(out_dir) / MCAP_NAME, waypoints=waypoints, fault=fault)
    return [*files, path]


def write_waypoints(waypoints, out_dir: str | Path) -> Path:
    """``out_dir/WAYPOINTS_NAME``: the (w, 5) waypoints a run followed."""
    path = Path(out_dir) / WAYPOINTS_NAME
    values = np.asarray(waypoints, dtype=float).reshape(-1, len(WAYPOINT_COLUMNS))
    np.savetxt(path, values, fmt="%.17g", delimiter=",", header=",".join(WAYPOINT_COLUMNS))
    return path


def read_waypoints(run_dir: str | Path) -> np.ndarray | None:
    """The (w, 5) waypoints ``write_waypoints`` left in a run folder; None when it has none.
    ConfigError ``waypoints.csv`` when the file is there but not such a table."""
    from twosr_drake.errors import ConfigError

    path = Path(run_dir) / WAYPOINTS_NAME
    if not path.is_file():
        return None
    try:
        values = np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError) as e:
        raise ConfigError(WAYPOINTS_NAME, f"cannot be read: {e}", str(run_dir)) from None
    if values.shape[1:] != (len(WAYPOINT_COLUMNS),) or not np.isfinite(values).all():
        raise ConfigError(
            WAYPOINTS_NAME,
            f"needs rows of {len(WAYPOINT_COLUMNS)} finite numbers "
            f"({', '.join(WAYPOINT_COLUMNS)}), got shape {values.shape}",
            str(run_dir),
        )
    return values


def _manifest(run_dir: Path) -> dict:
    import yaml

    from twosr_drake.run_folder import MANIFEST_NAME

    path = run_dir / MANIFEST_NAME
    if not path.is_file():
        return {}
    try:
        manifest = yaml.safe_load(path.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError):
        return {}
    return manifest if isinstance(manifest, dict) else {}


def _hardware_outcome(manifest: dict) -> tuple[str, str]:
    """(termination, fault) of a hardware run from its run.yaml outcome, "TERMINATION" or
    "TERMINATION (NAME: reason)" (cli._run_hardware)."""
    outcome = str(manifest.get("outcome", "unknown"))
    termination, _, rest = outcome.partition(" (")
    return termination, rest[:-1] if rest.endswith(")") else rest


def export_run_folder(run_dir: str | Path) -> Path:
    """Write RUN_DIR/run.mcap from a run folder's scenario.yaml and its log: log.npz (``twosr
    simulate``) or log.csv (``twosr run``, its outcome and fault from run.yaml). /plan/waypoints
    are the ones the run followed, from its waypoints.csv (``write_waypoints``): nothing is
    planned. run.mcap is added to run.yaml's files, so the folder stays the run's own.

    Raises ConfigError naming the folder when it is not a run folder.
    """
    import yaml

    from twosr_drake.errors import ConfigError
    from twosr_drake.run_folder import MANIFEST_NAME, SCENARIO_NAME
    from twosr_drake.scenario import load_scenario

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError("RUN_DIR", "no such folder", str(run_dir))
    if not (run_dir / SCENARIO_NAME).is_file():
        raise ConfigError(
            "RUN_DIR", f"holds no {SCENARIO_NAME}: not the folder of a twosr run", str(run_dir)
        )
    scenario = load_scenario(run_dir / SCENARIO_NAME)
    manifest = _manifest(run_dir)
    fault = ""
    if (run_dir / "log.npz").is_file():
        from twosr_drake.diagrams.simulation import SimulationLog

        try:
            log = SimulationLog.load(run_dir / "log.npz")
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError("log.npz", f"cannot be read: {e}", str(run_dir)) from None
    elif (run_dir / "log.csv").is_file():
        from twosr_drake.diagrams.incremental_log import read_incremental_log

        termination, fault = _hardware_outcome(manifest)
        try:
            log = read_incremental_log(
                run_dir / "log.csv",
                termination=termination,
                wall_time_s=float("nan"),
                scenario_name=scenario.name,
            )
        except (OSError, ValueError, IndexError) as e:
            raise ConfigError("log.csv", f"cannot be read: {e}", str(run_dir)) from None
    else:
        raise ConfigError(
            "RUN_DIR",
            "holds neither log.npz (twosr simulate) nor log.csv (twosr run)",
            str(run_dir),
        )
    if "configuration" not in log.signals:
        raise ConfigError("RUN_DIR", "its log holds no configuration", str(run_dir))
    waypoints = read_waypoints(run_dir)
    from twosr_drake.run_plan import needs_plan

    if waypoints is None and needs_plan(scenario):
        import logging

        # A plan made now is the run's only while the planner is unchanged: none is drawn.
        logging.getLogger("twosr").warning(
            f"{run_dir}: no {WAYPOINTS_NAME} (written by twosr runs since it was added): "
            "run.mcap has no /plan/waypoints"
        )
    path = write_mcap(log, scenario, run_dir / MCAP_NAME, waypoints=waypoints, fault=fault)
    if manifest and MCAP_NAME not in manifest.get("files", []):
        manifest["files"] = [*manifest.get("files", []), MCAP_NAME]
        (run_dir / MANIFEST_NAME).write_text(yaml.safe_dump(manifest, sort_keys=False))
    return path
