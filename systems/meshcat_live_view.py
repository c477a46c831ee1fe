"""MeshcatLiveView: the run drawn live in Drake's Meshcat while it goes (``--meshcat``)."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import EventStatus, LeafSystem

from twosr_drake.meshcat_scene import (
    ROOT,
    draw_plan,
    draw_robot,
    draw_static,
    pose_object,
    pose_robot,
    show_stiffness,
)
from twosr_drake.scenario_view import ScenarioView
from twosr_drake.systems.lifetime import weak_callback


def top_down_camera_position(scene: ScenarioView) -> np.ndarray:
    """Where the live view's camera looks down from (world, m): above the workspace's centre,
    high enough that Meshcat's default perspective camera (its vertical field of view) takes in
    the workspace and its margin (animation.view_margin_m) along its longer side (``scene``:
    the run's view, twosr_drake.scenario_view)."""
    x_min, y_min, x_max, y_max = scene.workspace_bounds
    half_extent_m = max(x_max - x_min, y_max - y_min) / 2.0 + scene.params.animation.view_margin_m
    half_fov_rad = np.radians(Meshcat.PerspectiveCamera().fov) / 2.0
    return np.array(
        [(x_min + x_max) / 2.0, (y_min + y_max) / 2.0, half_extent_m / np.tan(half_fov_rad)]
    )


class MeshcatLiveView(LeafSystem):
    """Publishes the robot, its bridge's stiffness and the object to Meshcat during a run.

    At initialization it draws the scene (twosr_drake.meshcat_scene: workspace, obstacles,
    manipulandum, goal, the planned path, the robot with its wheels) under ``ROOT``, replacing
    whatever was there, and points the camera down at the workspace; then every
    ``1 / animation.frames_per_second`` s of the run it poses the robot and the object and
    colours each bridge segment by its stiffness. It only publishes: no state, no output, so
    it changes nothing of the run it shows.

    Input ports:
        configuration (5): q = [x, y, theta, kappa1, kappa2].
        stiffness (2): per segment 1 flexible, 0 rigid: the physical phase in simulation, the
            FSM's belief on the robot (which measures no phase).
        object_pose (3): [x, y, yaw] of the manipulandum; only with ``moving_object``.

    Args:
        meshcat: the Meshcat to draw into (its URL is the user's to open).
        scene: the run's view (RunPlan.view, twosr_drake.scenario_view): workspace,
            obstacles, manipulandum, goal and params (robot, animation).
        waypoints: the VMMP plan's waypoints (w, 5), drawn as the path of {B}; None: no plan.
        transport_xy: a grasp task's transport reference points (n, 2); None: none.
        moving_object: the run moves the manipulandum (declares ``object_pose``).
    """

    __slots__ = ()

    def __init__(
        self,
        meshcat: Meshcat,
        scene: ScenarioView,
        *,
        waypoints=None,
        transport_xy=None,
        moving_object: bool = False,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._scene = scene
        self._waypoints = None if waypoints is None else np.asarray(waypoints, dtype=float)
        self._transport_xy = None if transport_xy is None else np.asarray(transport_xy, dtype=float)
        self._moving_object = moving_object
        self.DeclareVectorInputPort("configuration", 5)
        self.DeclareVectorInputPort("stiffness", 2)
        if moving_object:
            self.DeclareVectorInputPort("object_pose", 3)
        view = self._scene.params.animation
        self.DeclareInitializationPublishEvent(weak_callback(self._draw_scene))
        self.DeclarePeriodicPublishEvent(
            1.0 / view.frames_per_second, 0.0, weak_callback(self._publish)
        )

    def _draw_scene(self, context) -> EventStatus:
        meshcat, scene = self._meshcat, self._scene
        view = scene.params.animation
        meshcat.Delete(ROOT)
        draw_static(meshcat, scene, view, moving_object=self._moving_object)
        draw_plan(meshcat, view, self._waypoints, self._transport_xy)
        draw_robot(meshcat, scene.params.robot, view)
        centre = top_down_camera_position(scene)
        meshcat.SetCameraPose(centre, [centre[0], centre[1], 0.0])
        # The world axes at the origin would cover the floor plan; the grid stays, for scale.
        meshcat.SetProperty("/Axes", "visible", False)
        return self._publish(context)

    def _publish(self, context) -> EventStatus:
        meshcat, scene = self._meshcat, self._scene
        view = scene.params.animation
        pose_robot(
            meshcat, self.GetInputPort("configuration").Eval(context), scene.params.robot, view
        )
        stiffness = self.GetInputPort("stiffness").Eval(context)
        for j in (0, 1):
            show_stiffness(meshcat, j + 1, bool(stiffness[j] > 0.5), view.links_per_segment)
        if self._moving_object:
            pose_object(meshcat, self.GetInputPort("object_pose").Eval(context))
        # Meshcat's page then shows the realtime rate of the run.
        meshcat.SetSimulationTime(context.get_time())
        return EventStatus.Succeeded()
