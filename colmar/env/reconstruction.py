"""The multi-agent reconstruction environment: a PettingZoo ParallelEnv.

N agents share one scene and one team map. A step follows DESIGN.md's step
semantics: simultaneous move resolution, `d_before` renders, fusion of all N
frames, `d_after` renders, then rewards, metrics and observations. The episode
ends at `budget` steps (truncation) or, optionally, when no frontier remains
(termination).
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque
from typing import Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from colmar.env import rewards
from colmar.env.collision import blocked_by_scene, near_teammates, resolve_moves
from colmar.env.config import EnvConfig
from colmar.env.observations import ObservationBuilder, observation_space, pose_descriptors
from colmar.env.primitives import IS_TRANSLATION, apply_primitives, num_primitives
from colmar.errors import ConfigError
from colmar.geometry import PinholeCamera, extrinsic_matrices
from colmar.mapping.team import TeamMap
from colmar.mapping.tsdf import TSDFConfig, TSDFMap
from colmar.metrics import CoverageTracker, observable_mask, reconstruction_metrics
from colmar.scenes.scene import SceneParams
from colmar.scenes.spec import SceneSource, parse_scene_specs
from colmar.stages import stage

REWARD_TERMS = ("coverage", "team", "stagnation", "collision", "crowding")


# What depends only on (scene, env config), shared by every env of the process: the scene (mesh, ray-casting
# scene, flight volume, GT samples), its observation builder and a coverage tracker whose GT buckets and
# observable set each env's episode copy reads. Each env keeps its own maps and seen-state (`_scene_cache`).
_SHARED_SCENE_STATE: OrderedDict = OrderedDict()


def _trim(cache: OrderedDict, size: int) -> None:
    while len(cache) > size:
        cache.popitem(last=False)


def _shared_scene_state(source: SceneSource, config: EnvConfig, params: SceneParams, camera: PinholeCamera):
    key = (source, config)
    if key in _SHARED_SCENE_STATE:
        _SHARED_SCENE_STATE.move_to_end(key)
    else:
        scene = source.load(params)
        _SHARED_SCENE_STATE[key] = (scene, ObservationBuilder(scene.grid, scene.bounds, config),
                                    CoverageTracker(scene.gt_points, observable=observable_mask(scene, camera)))
        _trim(_SHARED_SCENE_STATE, config.scenes_in_memory)
    return _SHARED_SCENE_STATE[key]


def forget_shared_scene_state() -> None:
    """Drop every scene's in-memory state in this process (a benchmark measuring first uses from disk)."""
    _SHARED_SCENE_STATE.clear()


def scene_params_of(config: EnvConfig) -> SceneParams:
    """How the env config turns a mesh into a scene: the agents' radius and the occupancy cell."""
    return SceneParams(agent_radius=config.agent_radius, cell_size=config.map.cell_size)


def camera_of(config: EnvConfig) -> PinholeCamera:
    sensor = config.sensor
    return PinholeCamera(sensor.width, sensor.height, sensor.hfov_deg, sensor.max_range)


def reward_camera_of(config: EnvConfig) -> PinholeCamera:
    """The camera the reward's TSDF renders use: the sensor's, on a grid `reward.gain_stride` times coarser."""
    sensor, stride = config.sensor, config.reward.gain_stride
    if sensor.width % stride or sensor.height % stride:
        raise ConfigError(f"env.reward.gain_stride: {stride} does not divide the sensor's "
                          f"{sensor.width}x{sensor.height} pixels", key="env.reward.gain_stride")
    return PinholeCamera(sensor.width // stride, sensor.height // stride, sensor.hfov_deg, sensor.max_range)


class ReconstructionEnv(ParallelEnv):
    metadata = {"name": "colmar_reconstruction_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, scenes: str | Sequence[SceneSource] = "procedural:0", config: EnvConfig = EnvConfig()):
        self.config = config
        self.sources = parse_scene_specs(scenes) if isinstance(scenes, str) else list(scenes)
        if not self.sources:
            raise ValueError("ReconstructionEnv needs at least one scene")
        self.scene_params = scene_params_of(config)
        self.tsdf_config = TSDFConfig(voxel_size=config.map.voxel_size, block_resolution=config.map.block_resolution,
                                      trunc_voxels=config.map.trunc_voxels, depth_max=config.sensor.max_range)
        self.camera = camera_of(config)
        self.reward_camera = reward_camera_of(config)
        self.possible_agents = [f"agent_{i}" for i in range(config.num_agents)]
        self.agents: list[str] = []
        self._observation_space = observation_space(config)
        self._action_space = spaces.Discrete(num_primitives(config.stay_action))
        self._rng = np.random.default_rng()
        # Per scene, everything that depends only on it; one TSDF serves them all (reset clears it).
        self._scene_cache: OrderedDict[SceneSource, tuple] = OrderedDict()
        self._tsdf: TSDFMap | None = None
        self.scene = None

    # ---------------------------------------------------------------- spaces
    def observation_space(self, agent: str) -> spaces.Dict:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_space

    # ---------------------------------------------------------------- episode
    def _activate_scene(self, source: SceneSource) -> None:
        """Make `source` the current scene; its derived state is built once and kept (LRU, scenes_in_memory)."""
        if source in self._scene_cache:
            self._scene_cache.move_to_end(source)
        else:
            scene, builder, coverage = _shared_scene_state(source, self.config, self.scene_params, self.camera)
            if self._tsdf is None:
                self._tsdf = TSDFMap(self.tsdf_config)
            team_map = TeamMap(scene, self.tsdf_config, self.config.map.visit_cell_size,
                               self.config.map.min_frontier_cluster, tsdf=self._tsdf)
            self._scene_cache[source] = (scene, team_map, builder, coverage.episode_copy())
            _trim(self._scene_cache, self.config.scenes_in_memory)
        self.scene, self.team_map, self.builder, self.coverage = self._scene_cache[source]

    def preload_scenes(self) -> list[float]:
        """Build the in-memory state of every scene (up to scenes_in_memory) now, so that no later reset
        pays a scene's first use; returns the seconds each scene took. The current scene stays current."""
        current = self.scene_index if self.scene is not None else None
        seconds = []
        for source in self.sources[:self.config.scenes_in_memory]:
            started = time.perf_counter()
            self._activate_scene(source)
            seconds.append(time.perf_counter() - started)
        if current is not None:
            self._activate_scene(self.sources[current])
        return seconds

    def reset(self, seed: int | None = None, options: dict | None = None):
        with stage("env.reset"):
            return self._reset(seed, options)

    def _reset(self, seed: int | None, options: dict | None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = options or {}
        index = options.get("scene_index", int(self._rng.integers(len(self.sources))))
        self._activate_scene(self.sources[index])
        self.scene_index = index
        self.team_map.reset()
        self.coverage.reset()
        starts = options.get("start_poses")
        self.poses = np.array(starts, dtype=np.float64) if starts is not None else \
            self.scene.sample_start_poses(self.config.num_agents, self._rng)
        self.agents = list(self.possible_agents)
        self.step_count = 0
        self.blocked_moves = 0
        self.coverage_curve: list[float] = []
        self.team_map.visits.visit(self.poses[:, :3])
        self._sense_and_fuse()  # the team sees its start views before the first decision
        history = self.config.observation.pose_history
        self.pose_history = deque([pose_descriptors(self.poses, self.scene.bounds)] * history, maxlen=history)
        window = self.config.reward.stag_window
        self.position_history = deque([self.poses[:, :3].copy()] * (window + 1), maxlen=window + 1)
        infos = {agent: {"scene": self.scene.name} for agent in self.agents}
        return self._observations(), infos

    def _sense_and_fuse(self):
        extrinsics = extrinsic_matrices(self.poses)
        with stage("env.render"):
            depths, rgbs = self.scene.renderer.render(self.camera, extrinsics)
        order = None
        if self.config.reward.credit == "marginal":  # who fuses first rotates, so no agent is always first
            order = np.roll(np.arange(len(self.poses)), -self.step_count)
        fusion = self.team_map.fuse_step(depths, rgbs, self.camera, extrinsics, self.reward_camera, order)
        with stage("env.coverage"):
            self.coverage.update(depths, self.camera, extrinsics)
        self.depths = depths
        return extrinsics, fusion

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise KeyError(f"no action for {', '.join(missing)}")
        action_array = np.array([int(actions[agent]) for agent in self.agents])
        config = self.config
        previous = self.poses
        with stage("env.moves"):
            proposed = apply_primitives(previous, action_array, config.translation_step,
                                        np.deg2rad(config.rotation_step_deg), np.deg2rad(config.max_pitch_deg))
            blocked = resolve_moves(self.scene, previous[:, :3], proposed[:, :3], config.agent_radius)
            self.poses = np.where(blocked[:, None], previous, proposed)
            entered_new_cell = self.team_map.visits.visit(self.poses[:, :3]) & ~blocked

        extrinsics, fusion = self._sense_and_fuse()
        with stage("env.reward"):
            terms, gained = self._reward_terms(fusion, extrinsics, previous, blocked, entered_new_cell, action_array)

        self.step_count += 1
        self.blocked_moves += int(blocked.sum())
        self.coverage_curve.append(self.coverage.coverage())
        self.pose_history.append(pose_descriptors(self.poses, self.scene.bounds))
        truncated = self.step_count >= config.budget
        terminated = config.end_without_frontier and self.team_map.frontier_cells == 0 and not truncated
        observations = self._observations()
        shared_info = {"coverage": self.coverage_curve[-1], "coverage_all": self.coverage.coverage_all(),
                       "frontier_ratio": self.team_map.frontier_ratio(), "step": self.step_count,
                       "newly_occupied": int(len(fusion.newly_occupied))}
        infos = {}
        for i, agent in enumerate(self.agents):
            infos[agent] = {**shared_info, "blocked": bool(blocked[i]), "gained_pixels": int(gained[i].sum()),
                            "reward_terms": {name: float(terms[name][i]) for name in REWARD_TERMS}}
        agents = list(self.agents)
        if truncated or terminated:
            self.agents = []
        return (observations, {a: float(terms["total"][i]) for i, a in enumerate(agents)},
                {a: bool(terminated) for a in agents}, {a: bool(truncated) for a in agents}, infos)

    def _reward_terms(self, fusion, extrinsics, previous, blocked, entered_new_cell, action_array):
        """The reward terms of DESIGN.md (and the gained-pixel masks they start from) for this step."""
        config, reward_config, n_alive = self.config, self.config.reward, len(self.agents)
        gained = rewards.gained_pixels(fusion.depth_before, fusion.depth_after, config.map.voxel_size)
        cells = [self.team_map.occupancy.cells_hit(fusion.depth_after[i], self.reward_camera, extrinsics[i],
                                                   gained[i])
                 for i in range(n_alive)]
        self.position_history.append(self.poses[:, :3].copy())
        terms = rewards.combine_terms(
            rewards.unique_coverage_gain(rewards.local_coverage_gain(gained), entered_new_cell,
                                         rewards.overlap_factors(cells), reward_config),
            self._team_bonus(fusion),
            rewards.stagnation_penalty(
                np.all(np.isclose(self.poses, previous), axis=1),
                np.linalg.norm(self.position_history[-1] - self.position_history[0], axis=1),
                gained.reshape(n_alive, -1).any(axis=1), IS_TRANSLATION[action_array], reward_config),
            rewards.collision_penalty(blocked, reward_config),
            rewards.crowding_penalty(self.poses[:, :3], reward_config),
            reward_config)
        return terms, gained

    def _team_bonus(self, fusion) -> float | np.ndarray:
        if self.config.reward.credit == "shared":
            return rewards.team_bonus(len(fusion.newly_occupied), len(self.agents), self.config.reward)
        return rewards.team_bonus_shares(fusion.newly_occupied, fusion.hits_per_frame, self.config.reward)

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        with stage("env.observations"):
            return self._build_observations()

    def _build_observations(self) -> dict[str, dict[str, np.ndarray]]:
        spatial = self.builder.spatial(self.depths, self.team_map.top_down(), self.team_map.visited_on_grid(),
                                       self.poses)
        history = np.stack(self.pose_history, axis=1)  # (N, H, 7), oldest first
        current = pose_descriptors(self.poses, self.scene.bounds)
        observations = {agent: {"spatial": spatial[i], "pose": current[i], "pose_history": history[i]}
                        for i, agent in enumerate(self.possible_agents[:len(self.poses)])}
        if self.config.action_mask:
            for agent, mask in zip(observations, self.action_masks()):
                observations[agent]["action_mask"] = mask
        return observations

    def action_masks(self) -> np.ndarray:
        """(N, A) float32: 0 for each translation whose swept path would hit the scene, leave the flight
        volume or pass within 2r of a teammate where it stands now (its next move is not known in advance;
        without this, two agents that face each other can push into each other forever), else 1."""
        config, count = self.config, len(self.poses)
        actions = np.arange(self._action_space.n)
        proposals = apply_primitives(np.repeat(self.poses, len(actions), axis=0), np.tile(actions, count),
                                     config.translation_step, np.deg2rad(config.rotation_step_deg),
                                     np.deg2rad(config.max_pitch_deg))
        starts = np.repeat(self.poses[:, :3], len(actions), axis=0)
        blocked = blocked_by_scene(self.scene, starts, proposals[:, :3], config.agent_radius)
        if count > 1:
            owners = np.repeat(np.arange(count), len(actions))
            blocked |= near_teammates(starts, proposals[:, :3], owners, self.poses[:, :3], config.agent_radius)
        return (~blocked).reshape(count, len(actions)).astype(np.float32)

    # ---------------------------------------------------------------- metrics
    def episode_metrics(self, with_reconstruction: bool = True) -> dict:
        """The evaluation row of this episode so far (DESIGN.md, Metrics; percentages 0-100)."""
        agent_steps = self.step_count * len(self.poses)
        metrics = {"scene": self.scene.name, "agents": len(self.poses), "steps": self.step_count,
                   "coverage": self.coverage.coverage(), "coverage_all": self.coverage.coverage_all(),
                   "collision_rate": self.blocked_moves / agent_steps if agent_steps else 0.0}
        if with_reconstruction:
            points, _ = self.team_map.tsdf.extract_point_cloud()
            gt = self.scene.gt_points[self.coverage.observable] if self.coverage.observable is not None \
                else self.scene.gt_points
            quality = reconstruction_metrics(points, gt)
            metrics.update(accuracy=quality["accuracy"], chamfer_cm=quality["chamfer_cm"])
        return metrics

    def close(self) -> None:
        self._scene_cache.clear()
