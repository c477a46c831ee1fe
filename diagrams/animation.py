"""A run as a Meshcat animation in one self-contained HTML file, played offline in a browser.

The scene is drawn top-down (Set2dRenderMode) by ``twosr_drake.meshcat_scene``, the same
drawing as the live view's (``--meshcat``): the workspace, obstacles, manipulandum and goal,
and the robot with its wheels. A Meshcat recording holds only transforms and properties
(never new geometry), so a segment's changing curvature is shown by moving its links onto the
exact arc in every frame, and its physical stiffness by toggling the visibility of a
rigid-colored and a soft-colored box on each link. The page fits the workspace into the
window, centred, whatever the window's shape (``FIT_SCRIPT``).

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
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RotationMatrix

from twosr_drake.meshcat_scene import (  # noqa: F401
    LU_PATHS,
    OBJECT_PATH,
    ROOT,
    draw_robot,
    draw_static,
    extruded_polygon_mesh,
    link_path,
    link_poses,
    pose_object,
    pose_robot,
    show_stiffness,
)
from twosr_drake.params import AnimationParams, RobotParams
from twosr_drake.scenario import Scenario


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
    return Frames(
        time=times, configuration=q, stiffness=np.asarray(log.stiffness)[held], object_pose=obj
    )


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


def _record(
    meshcat: Meshcat, frames: Frames, robot: RobotParams, view: AnimationParams, fps: float
) -> None:
    """Record the kept frames' poses and every change of stiffness into the animation."""
    moving = (
        frames.configuration
        if frames.object_pose is None
        else np.hstack([frames.configuration, frames.object_pose])
    )
    keep = keyframe_mask(moving, view.still_tolerance)
    flexible = frames.stiffness > 0.5
    changed = np.vstack([np.ones((1, 2), dtype=bool), flexible[1:] != flexible[:-1]])
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    for k in range(len(frames.time)):
        # MeshcatAnimation floors time * fps to a frame; half a frame later makes frame k exact.
        time_s = (k + 0.5) / fps
        if keep[k]:
            pose_robot(meshcat, frames.configuration[k], robot, view, time_s)
            if frames.object_pose is not None:
                pose_object(meshcat, frames.object_pose[k], time_s)
        for j in np.flatnonzero(changed[k]):
            show_stiffness(
                meshcat, int(j) + 1, bool(flexible[k, j]), view.links_per_segment, time_s
            )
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


_FIT = """
<script>
  // Meshcat keeps an orthographic camera's left edge and height when the pane resizes and
  // widens or narrows it to the right, so a view fitted to one window shape fills only part
  // of another (or cuts it off). This fits the workspace and its margin into the pane,
  // centred, once the page is built and on every resize.
  (function () {{
    const box = {box};
    function fit() {{
      const camera = viewer.camera, pane = viewer.dom_element;
      const w = pane.offsetWidth, h = pane.offsetHeight;
      if (!camera.isOrthographicCamera || !(w > 0 && h > 0)) return;
      const scale = Math.max((box.xmax - box.xmin) / w, (box.ymax - box.ymin) / h);
      const cx = (box.xmin + box.xmax) / 2, cy = (box.ymin + box.ymax) / 2;
      camera.left = cx - scale * w / 2;
      camera.right = cx + scale * w / 2;
      camera.bottom = cy - scale * h / 2;
      camera.top = cy + scale * h / 2;
      camera.updateProjectionMatrix();
      viewer.set_dirty();
    }}
    const resize = viewer.set_3d_pane_size.bind(viewer);
    viewer.set_3d_pane_size = function (w, h) {{ resize(w, h); fit(); }};
    fit();
  }})();
</script>
"""


def fit_view_html(xmin: float, xmax: float, ymin: float, ymax: float) -> str:
    """The script that fits the box [xmin, xmax] x [ymin, ymax] (world, m) into the page's
    pane, centred, now and whenever the window is resized."""
    import json

    return _FIT.format(box=json.dumps({"xmin": xmin, "xmax": xmax, "ymin": ymin, "ymax": ymax}))


def time_readout_html(playback: TimeMap, motion_speed: float, fast_forward: bool) -> str:
    """The overlay (a div and its script) that shows the simulated time while the page plays."""
    import json

    data = json.dumps(
        {
            "simulated_s": [round(v, 6) for v in playback.simulated_s.tolist()],
            "animation_s": [round(v, 6) for v in playback.animation_s.tolist()],
            "speed": playback.speed.tolist(),
            "motion_speed": motion_speed,
            "fast_forward": fast_forward,
        }
    )
    return _READOUT.format(id=READOUT_ID, map=data)


def write_animation(
    log,
    scenario: Scenario,
    path: str | Path,
    *,
    meshcat: Meshcat | None = None,
    frames_per_second: float | None = None,
    speed: float | None = None,
) -> Path:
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
    box = dict(
        xmin=ws.x_min - margin,
        xmax=ws.x_max + margin,
        ymin=ws.y_min - margin,
        ymax=ws.y_max + margin,
    )
    meshcat.Set2dRenderMode(
        X_WC=RigidTransform(RotationMatrix.MakeXRotation(-np.pi / 2), [0, 0, view.camera_height_m]),
        **box,
    )
    playback = time_map(log, view, speed)
    frames = resample(log, fps, playback)
    draw_static(meshcat, scenario, view, moving_object=frames.object_pose is not None)
    draw_robot(meshcat, robot, view)
    # The live scene shows the first frame, for a viewer that pauses before playing.
    pose_robot(meshcat, frames.configuration[0], robot, view)
    if frames.object_pose is not None:
        pose_object(meshcat, frames.object_pose[0])
    for j in (0, 1):
        show_stiffness(
            meshcat, j + 1, bool(frames.stiffness[0, j] > 0.5), view.links_per_segment, None
        )
    _record(meshcat, frames, robot, view, fps)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    readout = time_readout_html(
        playback, view.motion_speed if speed is None else speed, fast_forward=speed is None
    )
    html = meshcat.StaticHtml()
    # The overlay goes last in the body, after the script that creates ``viewer``.
    cut = html.rindex("</body>")
    path.write_text(html[:cut] + readout + fit_view_html(**box) + html[cut:])
    return path
