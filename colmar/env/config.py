"""Configuration of the multi-agent reconstruction environment (DESIGN.md defaults)."""

from __future__ import annotations

from dataclasses import dataclass

from colmar.config import option, section


@dataclass(frozen=True)
class SensorConfig:
    width: int = option(64, "policy depth image width (pixels)", low=8, high=1024)
    height: int = option(64, "policy depth image height (pixels)", low=8, high=1024)
    hfov_deg: float = option(90.0, "horizontal field of view (degrees)", low=10.0, high=170.0)
    max_range: float = option(8.0, "sensor range (m); farther hits read as invalid depth 0", low=0.5, high=50.0)


@dataclass(frozen=True)
class MapConfig:
    voxel_size: float = option(0.05, "TSDF voxel size (m)", low=0.005, high=0.5)
    block_resolution: int = option(8, "TSDF voxels per block side", choices=(4, 8, 16))
    trunc_voxels: float = option(8.0, "TSDF truncation distance in voxels", low=1.0, high=32.0)
    cell_size: float = option(0.1, "occupancy cell size (m)", low=0.02, high=1.0)
    visit_cell_size: float = option(0.5, "floor-plan cell size of the visit map (m)", low=0.1, high=5.0)
    min_frontier_cluster: int = option(5, "frontier clusters smaller than this many cells are ignored", low=1)


@dataclass(frozen=True)
class ObservationConfig:
    map_size: int = option(64, "side of every spatial observation channel after resampling", low=8, high=512)
    ego_extent: float = option(6.4, "side of the ego-centric occupancy crop (m)", low=0.5, high=50.0)
    pose_history: int = option(8, "number of past poses in the temporal observation", low=1, high=64)


@dataclass(frozen=True)
class RewardConfig:
    w_ucov: float = option(1.0, "weight of the unique-coverage gain", low=0.0)
    b_new: float = option(0.1, "bonus for entering a visit cell no agent entered this episode", low=0.0)
    w_team: float = option(0.5, "weight of the team bonus (newly occupied cells / n_alive)", low=0.0)
    team_cell_scale: float = option(100.0, "newly occupied cells per unit of team bonus", low=1e-6)
    p_stag: float = option(0.05, "stagnation penalty", low=0.0)
    stag_window: int = option(8, "steps over which net displacement is measured for stagnation", low=1)
    stag_min_displacement: float = option(0.25, "net displacement (m) under which motion is weak", low=0.0)
    p_col: float = option(0.2, "penalty per blocked move", low=0.0)
    p_crowd: float = option(0.1, "crowding penalty at zero distance to the nearest teammate", low=0.0)
    crowd_radius: float = option(1.0, "distance (m) beyond which crowding costs nothing", low=1e-6)
    unique_coverage: bool = option(True, "divide gains by overlap (off: plain g_lcov, an ablation)")
    team_bonus: bool = option(True, "add the team bonus (off: an ablation)")
    penalties: bool = option(True, "apply stagnation, collision and crowding penalties (off: an ablation)")
    credit: str = option("shared", "who a step's gains are credited to. shared: DESIGN.md (every d_before before "
                                   "all frames are fused, every d_after after; the team bonus split evenly). "
                                   "marginal: frames are fused one agent at a time (the first agent rotates each "
                                   "step), so an agent's gained pixels are what its own frame added to its view, and "
                                   "each newly occupied cell's bonus is split among the agents whose frame hit it. "
                                   "Both give one agent the same reward", choices=("shared", "marginal"))
    gain_stride: int = option(1, "render d_before and d_after at 1/stride of the sensor's width and height, so "
                                 "g_lcov is the gained fraction on that coarser pixel grid (1: DESIGN.md exactly; "
                                 "2 or 4: cheaper steps, the TSDF casts cost ~0.6x or ~0.3x)", choices=(1, 2, 4))


@dataclass(frozen=True)
class EnvConfig:
    num_agents: int = option(4, "team size N", low=1, high=8)
    budget: int = option(300, "steps per agent per episode (T)", low=1)
    stay_action: bool = option(False, "add an 11th primitive that keeps the pose")
    agent_radius: float = option(0.15, "agent collision radius r (m)", low=0.01, high=1.0)
    translation_step: float = option(0.25, "length of a translation primitive (m)", low=0.01, high=2.0)
    rotation_step_deg: float = option(15.0, "yaw/pitch primitive step (degrees)", low=1.0, high=90.0)
    max_pitch_deg: float = option(45.0, "pitch is clamped to +-this (degrees)", low=0.0, high=89.0)
    end_without_frontier: bool = option(True, "end the episode early when no frontier remains")
    action_mask: bool = option(False, "add an 'action_mask' observation: 0 for translations known to collide "
                                      "with the scene, leave the flight volume or run into a teammate where it "
                                      "stands (for policy.action_masking)")
    scenes_in_memory: int = option(64, "scenes whose derived state (ray-casting scene, GT samples and their "
                                       "buckets, observable set, flight volume; shared by a process's envs) stays "
                                       "in memory, so a reset into one recomputes nothing; ~15 MB each", low=1)
    sensor: SensorConfig = section(SensorConfig, "policy camera")
    map: MapConfig = section(MapConfig, "shared TSDF and occupancy grids")
    observation: ObservationConfig = section(ObservationConfig, "observation shapes")
    reward: RewardConfig = section(RewardConfig, "reward weights and ablation switches")
