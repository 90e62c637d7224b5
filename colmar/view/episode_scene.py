"""One saved episode in a viser scene: each agent's trajectory and one camera frustum per saved view
(in the agent's colour, the view's RGB on it), the agents' poses at the chosen step, the team's fused
TSDF mesh, the team's occupancy/frontier map at that step on the floor, and a GUI folder with the step
slider, the coverage so far and the clicked view's RGB-D."""

from __future__ import annotations

import numpy as np
import trimesh

from colmar.view.data import Episode
from colmar.view.geometry import camera_pose
from colmar.view.palette import agent_colour, depth_image, floor_map_image

VIEW_FRUSTUM_SCALE = 0.12  # metres: small beside a room, still easy to click
POSE_FRUSTUM_SCALE = 0.3  # the agents' current poses stand out from the views behind them
TRAJECTORY_THICKNESS = 0.02  # metres
FLOOR_MAP_LIFT = 0.03  # metres above the scene's floor, which would hide a map laid on it (and rugs)


class EpisodeScene:
    """Scene nodes under `root` ("" for the top level; `{root}/frustums/...`, `{root}/trajectories/agent_K`,
    `{root}/poses/agent_K`, `{root}/tsdf_mesh`, `{root}/floor_map`) and a GUI folder; `show_step(k)`
    replays the episode to step k: the frustums of the views up to k, the poses and the floor map at k."""

    def __init__(self, server, episode: Episode, root: str):
        self.episode = episode
        self.root = root
        self.step = None
        self.tsdf_mesh = self._add_tsdf_mesh(server)
        self.trajectories = [self._add_trajectory(server, agent) for agent in range(episode.agent_count)]
        self.frustums = [self._add_view_frustum(server, index) for index in range(len(episode.steps))]
        self.poses = [self._add_pose(server, agent) for agent in range(episode.agent_count)]
        self.floor_map = self._add_floor_map(server)
        self.folder = server.gui.add_folder(f"episode: {episode.label}")
        with self.folder:
            server.gui.add_markdown(self._summary())
            self.slider = server.gui.add_slider("step", min=0, max=episode.last_step, step=1,
                                                initial_value=episode.last_step)
            self.progress = server.gui.add_markdown("")
            if self.tsdf_mesh is not None:
                tsdf_toggle = server.gui.add_checkbox("team's TSDF mesh", initial_value=False)
                tsdf_toggle.on_update(lambda _: setattr(self.tsdf_mesh, "visible", tsdf_toggle.value))
            if self.floor_map is not None:
                self.floor_toggle = server.gui.add_checkbox("team's map on the floor (white unknown, blue free, "
                                                            "green frontier, red occupied)", initial_value=True)
                self.floor_toggle.on_update(lambda _: setattr(self.floor_map, "visible", self.floor_toggle.value))
            self.view_caption = server.gui.add_markdown("")
            self.rgb = server.gui.add_image(episode.rgb[0], label="RGB")
            self.depth = server.gui.add_image(depth_image(episode.depth[0], episode.camera.max_range),
                                              label="depth (turbo: near blue, far red)")
        self.slider.on_update(lambda _: self.show_step(self.slider.value))
        self.show_step(episode.last_step)
        self.select_view(len(episode.steps) - 1)

    def show_step(self, step: int) -> None:
        """The frustums of the views at steps <= `step`, each agent's pose at `step`, coverage so far;
        only the frustums whose visibility changes are sent to the browser."""
        episode = self.episode
        for frustum, view_step in zip(self.frustums, episode.steps):
            if frustum.visible != (view_step <= step):
                frustum.visible = bool(view_step <= step)
        for agent, pose in enumerate(self.poses):
            view = self._view_of(agent, step)
            pose.wxyz, pose.position = camera_pose(episode.extrinsics[view])
        if self.floor_map is not None and step != self.step:
            self.floor_map.image = floor_map_image(episode.floor_maps.at(step))
        coverage = episode.coverage_at(step)
        final = episode.metrics.get("coverage")
        if coverage is not None:
            note = f": coverage so far {coverage:.1f} %"
        elif episode.coverage_curve is not None:
            note = " (the start views; coverage is recorded from step 1)"
        else:
            note = f" (coverage after the last step: {final} %; this episode was saved without its curve)"
        self.progress.content = f"**step {step} of {episode.last_step}**{note}"
        self.step = step

    def select_view(self, index: int) -> None:
        """Show view `index`'s RGB and depth in the GUI (what a click on its frustum does)."""
        episode = self.episode
        self.rgb.image = episode.rgb[index]
        self.depth.image = depth_image(episode.depth[index], episode.camera.max_range)
        self.view_caption.content = f"view of agent {episode.agents[index]} at step {episode.steps[index]}"

    @property
    def shown_frustums(self) -> int:
        return sum(frustum.visible for frustum in self.frustums)

    def set_visible(self, visible: bool) -> None:
        """Show or hide the whole episode, nodes and GUI (an evaluation job shows one method at a time)."""
        for handle in (*self.trajectories, *self.poses):
            handle.visible = visible
        for frustum, view_step in zip(self.frustums, self.episode.steps):
            frustum.visible = visible and bool(view_step <= self.step)
        if self.tsdf_mesh is not None and not visible:
            self.tsdf_mesh.visible = False
        if self.floor_map is not None:
            self.floor_map.visible = visible and self.floor_toggle.value
        self.folder.visible = visible

    def _view_of(self, agent: int, step: int) -> int:
        """Index of `agent`'s view at `step` (its last one, where its episode ended earlier)."""
        episode = self.episode
        candidates = np.flatnonzero((episode.agents == agent) & (episode.steps <= step))
        return int(candidates[np.argmax(episode.steps[candidates])])

    def _summary(self) -> str:
        metrics = self.episode.metrics
        return (f"{metrics.get('method')} on {metrics.get('scene')}: N = {metrics.get('agents')}, "
                f"T = {metrics.get('budget')}, seed {metrics.get('seed')}; coverage {metrics.get('coverage')} %, "
                f"Chamfer {metrics.get('chamfer_cm')} cm. Click a frustum for its view.")

    def _add_tsdf_mesh(self, server):
        if self.episode.tsdf_mesh is None:
            return None
        mesh = trimesh.load(self.episode.tsdf_mesh, force="mesh", process=False)
        if not len(mesh.faces):  # nothing fused: no mesh to toggle
            return None
        return server.scene.add_mesh_trimesh(f"{self.root}/tsdf_mesh", mesh, visible=False)

    def _add_floor_map(self, server):
        floor = self.episode.floor_maps
        if floor is None:
            return None
        size = np.array(floor.codes.shape[1:]) * floor.cell_size
        centre = (*(floor.origin + size / 2), floor.floor_height + FLOOR_MAP_LIFT)
        return server.scene.add_image(f"{self.root}/floor_map", floor_map_image(floor.at(0)), float(size[0]),
                                      float(size[1]), format="png", position=centre, cast_shadow=False,
                                      receive_shadow=False)

    def _add_trajectory(self, server, agent: int):
        episode = self.episode
        views = np.flatnonzero(episode.agents == agent)
        views = views[np.argsort(episode.steps[views])]
        centers = np.stack([camera_pose(episode.extrinsics[view])[1] for view in views])
        segments = np.stack([centers[:-1], centers[1:]], axis=1) if len(centers) > 1 else np.repeat(
            centers[:, None], 2, axis=1)  # (segments, 2, 3); a lone start pose draws as a point
        return server.scene.add_line_segments(f"{self.root}/trajectories/agent_{agent}", segments,
                                              agent_colour(agent), thickness=TRAJECTORY_THICKNESS)

    def _add_view_frustum(self, server, index: int):
        episode = self.episode
        wxyz, position = camera_pose(episode.extrinsics[index])
        frustum = server.scene.add_camera_frustum(
            f"{self.root}/frustums/step_{episode.steps[index]:03d}_agent_{episode.agents[index]}",
            fov=episode.camera.vfov_rad, aspect=episode.camera.width / episode.camera.height,
            scale=VIEW_FRUSTUM_SCALE, color=agent_colour(episode.agents[index]), image=episode.rgb[index],
            format="jpeg", wxyz=wxyz, position=position)
        frustum.on_click(lambda _: self.select_view(index))
        return frustum

    def _add_pose(self, server, agent: int):
        return server.scene.add_camera_frustum(
            f"{self.root}/poses/agent_{agent}", fov=self.episode.camera.vfov_rad,
            aspect=self.episode.camera.width / self.episode.camera.height, scale=POSE_FRUSTUM_SCALE,
            color=agent_colour(agent), variant="filled", thickness=0.03)
