"""A run as a Meshcat animation in one self-contained HTML file, played offline in a browser.

The scene is drawn top-down (Set2dRenderMode): the workspace outline, the obstacles and the
manipulandum as extruded polygon meshes, the goal footprint as an outline, and the robot: two
LU boxes and each bridge segment as a chain of short rigid links. A Meshcat recording holds
only transforms and properties (never new geometry), so a segment's changing curvature is
shown by moving its links onto the exact arc in every frame, and its physical stiffness by
toggling the visibility of a rigid-colored and a soft-colored box on each link.

Polygons are triangle meshes (TriangleSurfaceMesh) rather than boxes: scenario obstacles are
any simple polygons (rotated quadrilaterals in the heart scenarios), and one mesh draws all of
them, rectangles included, without a special case.

Playback: a run spends most of its time standing still while a segment melts or solidifies
(about a minute per transition), so by default the animation plays the motion at
``AnimationParams.motion_speed`` and fast-forwards through those thermal waits at
``wait_speed`` (``TimeMap``); ``speed=`` plays the whole run at one speed instead. An overlay
in the page reads the simulated time (and the fast-forward factor) off the player's clock.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import shapely
from pydrake.geometry import Box, Meshcat, Rgba, SurfaceTriangle, TriangleSurfaceMesh
from pydrake.math import RigidTransform, RotationMatrix
from shapely.geometry import Polygon

from twosr_drake.geometry import SIGMA, robot_geometry, segment_point
from twosr_drake.params import AnimationParams, RobotParams
from twosr_drake.scenario import Scenario

ROOT = "/twosr"
"""Meshcat path under which everything of the animation is drawn."""

LU_PATHS = (f"{ROOT}/robot/head_lu", f"{ROOT}/robot/tail_lu")
OBJECT_PATH = f"{ROOT}/object"
"""Meshcat path of a moving manipulandum, drawn in its own frame and posed per frame."""
"""Animated paths of the head (LU1) and tail (LU2) boxes."""

COLORINGS = ("rigid", "soft")
"""Child boxes of every link; exactly one is visible, per the segment's physical stiffness."""


def link_path(segment: int, link: int) -> str:
    """Meshcat path of link ``link`` (0 nearest {B}) of bridge segment 1 or 2."""
    return f"{ROOT}/robot/segment{segment}/link{link:02d}"


@dc.dataclass(frozen=True)
class TimeMap:
    """Piecewise-linear map between simulated time and animation time (both from the log start).

    Fields:
        simulated_s: knot times in the run (s), increasing, first 0.
        animation_s: the same knots on the animation's clock (s), increasing, first 0.
        speed: simulated seconds per animation second on each piece (len(knots) - 1).
    """

    simulated_s: np.ndarray
    animation_s: np.ndarray
    speed: np.ndarray

    @property
    def duration_s(self) -> float:
        """Length of the animation (s)."""
        return float(self.animation_s[-1])

    def to_simulation(self, animation_s) -> np.ndarray:
        """Simulated time (s) shown at animation time(s) animation_s."""
        return np.interp(animation_s, self.animation_s, self.simulated_s)

    def to_animation(self, simulated_s) -> np.ndarray:
        """Animation time (s) at which simulated time(s) simulated_s are shown."""
        return np.interp(simulated_s, self.simulated_s, self.animation_s)


def thermal_waits(log, view: AnimationParams) -> list[tuple[float, float]]:
    """(start s, end s) from the log start of every thermal wait of at least view.wait_min_s:
    a stretch where a stiffness transition is in progress (``transition_in_progress``) and the
    robot stands still (no entry of q moves more than view.still_tolerance)."""
    signals = getattr(log, "signals", {})
    if "transition_in_progress" not in signals or len(log.time) < 2:
        return []
    t = np.asarray(log.time, dtype=float) - log.time[0]
    q = np.asarray(log.configuration, dtype=float)
    busy = np.asarray(signals["transition_in_progress"]).reshape(len(t), -1)[:, 0] > 0.5
    still = np.max(np.abs(np.diff(q, axis=0)), axis=1) <= view.still_tolerance
    waiting = busy[:-1] & busy[1:] & still  # per interval [t_k, t_k+1]
    edges = np.flatnonzero(np.diff(np.r_[False, waiting, False].astype(int)))
    return [(t[a], t[b]) for a, b in zip(edges[::2], edges[1::2]) if t[b] - t[a] >= view.wait_min_s]


def time_map(log, view: AnimationParams, speed: float | None = None) -> TimeMap:
    """How the run is played: at ``speed`` throughout when given, else motion at
    view.motion_speed and thermal waits (``thermal_waits``) at view.wait_speed."""
    end = float(log.time[-1] - log.time[0])
    if speed is not None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"animation speed must be a positive number, got {speed!r}")
        pieces = [(0.0, end, float(speed))]
    else:
        pieces, t = [], 0.0
        for start, stop in thermal_waits(log, view):
            if start > t:
                pieces.append((t, start, view.motion_speed))
            pieces.append((start, stop, view.wait_speed))
            t = stop
        if end > t or not pieces:
            pieces.append((t, end, view.motion_speed))
    simulated = np.array([0.0] + [stop for _, stop, _ in pieces])
    rates = np.array([rate for _, _, rate in pieces])
    animation = np.concatenate([[0.0], np.cumsum(np.diff(simulated) / rates)])
    return TimeMap(simulated_s=simulated, animation_s=animation, speed=rates)


@dc.dataclass(frozen=True)
class Frames:
    """The log resampled to the animation's frame rate.

    Fields:
        time: simulated time of each frame from the log's start (s): frame k is shown at
            animation time k / frames_per_second, which the time map takes to simulated time.
        configuration: q at each frame (n, 5), linearly interpolated.
        stiffness: physical stiffness at each frame (n, 2), held from the last log sample
            (it is a step signal: 0 rigid, 1 flexible).
        object_pose: the object's [x, y, yaw] at each frame (n, 3), linearly interpolated
            (yaw unwrapped), when the log has one.
    """

    time: np.ndarray
    configuration: np.ndarray
    stiffness: np.ndarray
    object_pose: np.ndarray | None = None


def resample(log, frames_per_second: float, playback: TimeMap | None = None) -> Frames:
    """Resample a SimulationLog's configuration and stiffness to frames_per_second (Hz) of
    animation time; ``playback`` maps animation to simulated time (default: the same)."""
    t = np.asarray(log.time, dtype=float) - log.time[0]
    duration = t[-1] if playback is None else playback.duration_s
    # The epsilon keeps a frame that lands on the last sample despite rounding of t * fps.
    count = int(np.floor(duration * frames_per_second + 1e-9)) + 1
    times = np.arange(count) / frames_per_second
    if playback is not None:
        times = np.minimum(playback.to_simulation(times), t[-1])
    q = np.column_stack([np.interp(times, t, column) for column in log.configuration.T])
    held = np.searchsorted(t, times, side="right") - 1
    obj = None
    if "object_pose" in log.signals:
        pose = np.array(log.object_pose, dtype=float)
        pose[:, 2] = np.unwrap(pose[:, 2])
        obj = np.column_stack([np.interp(times, t, column) for column in pose.T])
    return Frames(time=times, configuration=q, stiffness=np.asarray(log.stiffness)[held],
                  object_pose=obj)


def keyframe_mask(configuration: np.ndarray, tolerance: float) -> np.ndarray:
    """Frames worth recording: the first, the last, and both ends of every move.

    A frame is dropped while q stays within ``tolerance`` (m, rad, 1/m per entry) of the last
    recorded pose; the frame just before q leaves that band is kept, so Meshcat's linear
    interpolation between kept frames holds the robot still instead of sliding it.
    """
    keep = np.zeros(len(configuration), dtype=bool)
    keep[[0, -1]] = True
    anchor = configuration[0]
    for k in range(1, len(configuration)):
        if np.max(np.abs(configuration[k] - anchor)) > tolerance:
            keep[k - 1] = keep[k] = True
            anchor = configuration[k]
    return keep


def link_poses(q, segment: int, robot: RobotParams, links: int) -> np.ndarray:
    """Planar poses [x (m), y (m), yaw (rad)] of the links of one segment, shape (links, 3).

    Link i covers arc lengths [i, i + 1] L / links from {B}; its centre is the arc point at
    the middle of that span and its x axis the arc tangent there, theta + sigma kappa s.
    """
    s = (np.arange(links) + 0.5) * robot.segment_length_m / links
    centres = segment_point(q, segment, s, robot)
    yaw = q[2] + SIGMA[segment - 1] * q[2 + segment] * s
    return np.column_stack([centres, yaw])


def _planar_transform(x: float, y: float, yaw: float, z: float) -> RigidTransform:
    return RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z])


def _rgba(values) -> Rgba:
    return Rgba(*values)


def extruded_polygon_mesh(polygon: Polygon, height_m: float) -> TriangleSurfaceMesh:
    """A prism over a simple polygon from z = 0 to height_m: both caps and the side walls.

    The caps come from shapely's constrained Delaunay triangulation, which stays inside
    non-convex outlines.
    """
    ring = np.asarray(polygon.exterior.coords)[:-1]
    n = len(ring)
    index = {tuple(p): i for i, p in enumerate(ring)}
    vertices = [np.array([x, y, z]) for z in (0.0, height_m) for x, y in ring]
    triangles = []
    for tri in shapely.constrained_delaunay_triangles(polygon).geoms:
        a, b, c = (index[tuple(p)] for p in np.asarray(tri.exterior.coords)[:3])
        # Wind each cap triangle counter-clockwise seen from above, so its normal points up.
        (ux, uy), (vx, vy) = ring[b] - ring[a], ring[c] - ring[a]
        if ux * vy - uy * vx < 0:
            b, c = c, b
        triangles += [SurfaceTriangle(a + n, b + n, c + n), SurfaceTriangle(a, c, b)]
    for i in range(n):
        j = (i + 1) % n
        triangles += [SurfaceTriangle(i, j, j + n), SurfaceTriangle(i, j + n, i + n)]
    return TriangleSurfaceMesh(triangles, vertices)


def _outline(meshcat: Meshcat, path: str, xy: np.ndarray, z: float, rgba) -> None:
    points = np.vstack([np.asarray(xy, dtype=float).T, np.full(len(xy), z)])
    meshcat.SetLine(path, points, rgba=_rgba(rgba))


def _draw_static(meshcat: Meshcat, scenario: Scenario, view: AnimationParams,
                 moving_object: bool = False) -> None:
    """Workspace outline, obstacles, manipulandum and the goal footprint (not animated; a
    moving object is drawn in its own frame at OBJECT_PATH, posed per frame)."""
    ws = scenario.workspace
    corners = [(ws.x_min, ws.y_min), (ws.x_max, ws.y_min), (ws.x_max, ws.y_max),
               (ws.x_min, ws.y_max), (ws.x_min, ws.y_min)]
    _outline(meshcat, f"{ROOT}/workspace", np.array(corners), view.line_lift_m, view.workspace_rgba)
    for i, polygon in enumerate(scenario.obstacle_polygons()):
        meshcat.SetObject(f"{ROOT}/obstacles/{i}",
                          extruded_polygon_mesh(polygon, view.obstacle_height_m),
                          _rgba(view.obstacle_rgba))
    manipulandum = scenario.manipulandum_polygon()
    if manipulandum is not None and moving_object:
        meshcat.SetObject(OBJECT_PATH, extruded_polygon_mesh(Polygon(scenario.manipulandum.outline),
                                                             view.obstacle_height_m),
                          _rgba(view.manipulandum_rgba))
    elif manipulandum is not None:
        meshcat.SetObject(f"{ROOT}/manipulandum",
                          extruded_polygon_mesh(manipulandum, view.obstacle_height_m),
                          _rgba(view.manipulandum_rgba))
    if scenario.goal.configuration is not None:
        footprint = robot_geometry(scenario.goal.configuration, scenario.params.robot).footprint()
        _outline(meshcat, f"{ROOT}/goal", np.asarray(footprint.exterior.coords),
                 view.line_lift_m, view.goal_rgba)


def _draw_robot(meshcat: Meshcat, robot: RobotParams, view: AnimationParams) -> None:
    """The LU boxes with their connectors and, per link, one box in each stiffness color.

    The connector is rigid and fixed to its LU, so it is drawn once in the LU's frame: it
    runs from the LU corner where the bridge meets it (x_LU = -sigma a/2, y_LU = a/2) a
    connector length away from the LU (geometry.lu_poses_and_ends).
    """
    h, half_a, c_len = view.body_height_m, robot.lu_side_m / 2.0, robot.connector_length_m
    for path, sigma in zip(LU_PATHS, SIGMA):
        meshcat.SetObject(f"{path}/box", Box(robot.lu_side_m, robot.lu_side_m, h),
                          _rgba(view.lu_rgba))
        meshcat.SetObject(f"{path}/connector", Box(c_len, robot.bridge_width_m, h),
                          _rgba(view.rigid_rgba))
        meshcat.SetTransform(f"{path}/connector",
                             _planar_transform(-sigma * (half_a + c_len / 2.0), half_a, 0.0, 0.0))
    link = Box(robot.segment_length_m / view.links_per_segment, robot.bridge_width_m, h)
    for segment in (1, 2):
        for i in range(view.links_per_segment):
            for coloring, rgba in zip(COLORINGS, (view.rigid_rgba, view.soft_rgba)):
                meshcat.SetObject(f"{link_path(segment, i)}/{coloring}", link, _rgba(rgba))


def _pose_robot(meshcat: Meshcat, q, robot: RobotParams, view: AnimationParams,
                time_s: float | None) -> None:
    """Place the LUs and links at configuration q, recorded at time_s when given."""
    z = view.body_height_m / 2.0
    for path, pose in zip(LU_PATHS, robot_geometry(q, robot).lu_poses):
        meshcat.SetTransform(path, _planar_transform(*pose.center, pose.theta, z), time_s)
    for segment in (1, 2):
        for i, (x, y, yaw) in enumerate(link_poses(q, segment, robot, view.links_per_segment)):
            meshcat.SetTransform(link_path(segment, i), _planar_transform(x, y, yaw, z), time_s)


def _show_stiffness(meshcat: Meshcat, segment: int, flexible: bool, links: int,
                    time_s: float | None) -> None:
    for i in range(links):
        for coloring in COLORINGS:
            meshcat.SetProperty(f"{link_path(segment, i)}/{coloring}", "visible",
                                (coloring == "soft") == flexible, time_s)


def _record(meshcat: Meshcat, frames: Frames, robot: RobotParams, view: AnimationParams,
            fps: float) -> None:
    """Record the kept frames' poses and every change of stiffness into the animation."""
    moving = frames.configuration if frames.object_pose is None else np.hstack(
        [frames.configuration, frames.object_pose])
    keep = keyframe_mask(moving, view.still_tolerance)
    flexible = frames.stiffness > 0.5
    changed = np.vstack([np.ones((1, 2), dtype=bool), flexible[1:] != flexible[:-1]])
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    for k in range(len(frames.time)):
        # MeshcatAnimation floors time * fps to a frame; half a frame later makes frame k exact.
        time_s = (k + 0.5) / fps
        if keep[k]:
            _pose_robot(meshcat, frames.configuration[k], robot, view, time_s)
            if frames.object_pose is not None:
                meshcat.SetTransform(OBJECT_PATH, _planar_transform(*frames.object_pose[k], 0.0), time_s)
        for j in np.flatnonzero(changed[k]):
            _show_stiffness(meshcat, j + 1, bool(flexible[k, j]), view.links_per_segment, time_s)
    meshcat.StopRecording()
    meshcat.PublishRecording()


READOUT_ID = "twosr-time-readout"
"""Element id of the time readout the page overlays on the Meshcat player."""

_READOUT = """
<div id="{id}" style="position: fixed; left: 12px; bottom: 12px; z-index: 10; padding: 4px 8px;
     font: 15px/1.3 monospace; background: rgba(255, 255, 255, 0.85); border-radius: 4px;">
  t = 0.0 s</div>
<script>
  // Simulated time of the run at the player's clock (viewer.animator.time), from the
  // piecewise-linear time map the animation was recorded with.
  (function () {{
    const map = {map};
    const readout = document.getElementById("{id}");
    function piece(a) {{
      let i = 0;
      while (i < map.speed.length - 1 && a > map.animation_s[i + 1]) i++;
      return i;
    }}
    function show() {{
      const a = Math.max(0, Math.min(viewer.animator.time || 0, map.animation_s[map.animation_s.length - 1]));
      const i = piece(a);
      const t = map.simulated_s[i] + (a - map.animation_s[i]) * map.speed[i];
      const total = map.simulated_s[map.simulated_s.length - 1];
      let text = "t = " + t.toFixed(1) + " s of " + total.toFixed(1) + " s simulated, ×" + map.speed[i];
      if (map.fast_forward && map.speed[i] !== map.motion_speed) text += " ▶▶ thermal wait";
      readout.textContent = text;
      requestAnimationFrame(show);
    }}
    show();
  }})();
</script>
"""


def time_readout_html(playback: TimeMap, motion_speed: float, fast_forward: bool) -> str:
    """The overlay (a div and its script) that shows the simulated time while the page plays."""
    import json

    data = json.dumps({"simulated_s": [round(v, 6) for v in playback.simulated_s.tolist()],
                       "animation_s": [round(v, 6) for v in playback.animation_s.tolist()],
                       "speed": playback.speed.tolist(), "motion_speed": motion_speed,
                       "fast_forward": fast_forward})
    return _READOUT.format(id=READOUT_ID, map=data)


def write_animation(log, scenario: Scenario, path: str | Path, *, meshcat: Meshcat | None = None,
                    frames_per_second: float | None = None, speed: float | None = None) -> Path:
    """Write a run as a self-contained HTML animation (Meshcat's StaticHtml) to path.

    Args:
        log: the run's SimulationLog (``time``, ``configuration``, ``stiffness``).
        scenario: the scenario that was run (workspace, obstacles, goal, params).
        path: the .html file to write.
        meshcat: the Meshcat to draw into; default a new one, closed when it is released.
            Everything is drawn under ROOT, which is cleared first, with its recording.
        frames_per_second: animation frame rate (Hz); default
            ``scenario.params.animation.frames_per_second``.
        speed: simulated seconds per animation second for the whole run; default (None)
            plays the motion at ``animation.motion_speed`` and fast-forwards through the
            thermal waits at ``animation.wait_speed``.
    """
    view = scenario.params.animation
    fps = float(frames_per_second if frames_per_second is not None else view.frames_per_second)
    robot = scenario.params.robot
    meshcat = meshcat if meshcat is not None else Meshcat()
    meshcat.Delete(ROOT)
    meshcat.DeleteRecording()
    ws, margin = scenario.workspace, view.view_margin_m
    meshcat.Set2dRenderMode(
        X_WC=RigidTransform(RotationMatrix.MakeXRotation(-np.pi / 2), [0, 0, view.camera_height_m]),
        xmin=ws.x_min - margin, xmax=ws.x_max + margin,
        ymin=ws.y_min - margin, ymax=ws.y_max + margin)
    playback = time_map(log, view, speed)
    frames = resample(log, fps, playback)
    _draw_static(meshcat, scenario, view, moving_object=frames.object_pose is not None)
    _draw_robot(meshcat, robot, view)
    # The live scene shows the first frame, for a viewer that pauses before playing.
    _pose_robot(meshcat, frames.configuration[0], robot, view, None)
    if frames.object_pose is not None:
        meshcat.SetTransform(OBJECT_PATH, _planar_transform(*frames.object_pose[0], 0.0), None)
    for j in (0, 1):
        _show_stiffness(meshcat, j + 1, bool(frames.stiffness[0, j] > 0.5), view.links_per_segment, None)
    _record(meshcat, frames, robot, view, fps)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    readout = time_readout_html(playback, view.motion_speed if speed is None else speed,
                                fast_forward=speed is None)
    html = meshcat.StaticHtml()
    # The overlay goes last in the body, after the script that creates ``viewer``.
    cut = html.rindex("</body>")
    path.write_text(html[:cut] + readout + html[cut:])
    return path
