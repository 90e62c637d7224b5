"""Baselines (greedy, frontier) and the oracle reference: action space, determinism, parts, and that they beat random."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import ndimage

from colmar.baselines import METHODS, check_method, make_policy, method_label
from colmar.baselines.frontier import FrontierPolicy, geodesic_distances, geodesic_distances_reference
from colmar.baselines.greedy import RayFan, candidate_poses
from colmar.baselines.oracle import count_new_visible, deviation_gains
from colmar.env import EnvConfig, ReconstructionEnv
from colmar.env.collision import blocked_by_scene
from colmar.env.config import ObservationConfig, SensorConfig
from colmar.errors import ColmarError
from colmar.geometry import extrinsic_matrices
from colmar.mapping.occupancy import OCCUPIED, UNKNOWN, GridSpec
from colmar.metrics import CoverageTracker
from colmar.rollout import run_episode
from colmar.scenes.spec import parse_scene_spec

SMALL = EnvConfig(num_agents=2, budget=8, sensor=SensorConfig(width=32, height=32),
                  observation=ObservationConfig(map_size=32))
ONE_ROOM = "procedural:3:rooms=1"


def test_registry_names_and_labels():
    assert {"random", "greedy", "frontier", "oracle"} <= set(METHODS)
    assert method_label("oracle") == "oracle (reference, GT access)" and method_label("greedy") == "greedy"
    assert method_label("ckpt:runs/x/last.pt@ours") == "ours"
    with pytest.raises(ColmarError, match="last.pt: checkpoint not found"):
        check_method("ckpt:runs/x/last.pt@ours")
    with pytest.raises(ColmarError, match="unknown method"):
        make_policy("nope")


def _episode_actions(method: str, seed: int, config: EnvConfig = SMALL) -> tuple[list, float]:
    env = ReconstructionEnv(ONE_ROOM, config)
    observations, _ = env.reset(seed=seed, options={"scene_index": 0})
    policy = make_policy(method)
    policy.reset(env, seed)
    taken = []
    while env.agents:
        actions = policy.act(env, observations)
        assert set(actions) == set(env.agents)
        for agent, action in actions.items():
            assert isinstance(action, int) and env.action_space(agent).contains(action)
        taken.append(dict(actions))
        observations, *_ = env.step(actions)
    return taken, env.coverage.coverage()


@pytest.mark.parametrize("method", ["greedy", "frontier", "oracle"])
def test_policy_stays_in_action_space_and_is_deterministic(method):
    first, coverage = _episode_actions(method, seed=1)
    assert len(first) == SMALL.budget and coverage > 0
    again, _ = _episode_actions(method, seed=1)
    assert again == first


def test_policies_handle_one_agent_and_the_stay_action():
    config = EnvConfig(num_agents=1, budget=5, stay_action=True, sensor=SensorConfig(width=32, height=32),
                       observation=ObservationConfig(map_size=32))
    for method in ("greedy", "frontier", "oracle"):
        actions, _ = _episode_actions(method, seed=0, config=config)
        assert len(actions) == 5


def test_ray_fan_counts_unknown_until_the_first_occupied_cell():
    from colmar.geometry import PinholeCamera

    grid = GridSpec(np.zeros(3), (40, 10, 10), 0.1)
    camera = PinholeCamera(8, 8, 10.0, 8.0)  # a narrow fan looking down +x
    fan = RayFan(camera, grid, rays=2)
    pose = np.array([[0.05, 0.5, 0.5, 0.0, 0.0]])
    state = np.zeros(grid.shape, dtype=np.uint8)
    open_cells = fan.visible_unknown(state, pose)[0]
    state[20] = OCCUPIED  # a wall at x = 2.0 m
    walled = fan.visible_unknown(state, pose)[0]
    assert 0 < len(walled) < len(open_cells)
    x_index = np.unravel_index(walled, grid.shape)[0]
    assert x_index.max() < 20 and np.all(state.reshape(-1)[walled] == UNKNOWN)
    state[:] = OCCUPIED
    assert len(fan.visible_unknown(state, pose)[0]) == 0


def test_geodesic_distance_goes_around_a_wall():
    free = np.ones((9, 9, 1), dtype=bool)
    free[4, :7, 0] = False  # a wall with a gap at y >= 7
    source = np.ravel_multi_index((2, 0, 0), free.shape)
    target = np.ravel_multi_index((6, 0, 0), free.shape)
    distance, _ = geodesic_distances(free, source, 1.0)
    assert distance[source] == 0 and np.isinf(distance[np.ravel_multi_index((4, 0, 0), free.shape)])
    # Straight across is 4; around the wall's end: 10 straight + 4 diagonal cells.
    assert distance[target] == pytest.approx(10 + 4 * np.sqrt(2))


def test_the_view_target_is_the_whole_grid_dilations_at_the_faces_and_inside():
    """`view_target` dilates the cluster in its bounding box plus one cell: the same point as the dilation of
    the whole grid, for clusters against the grid's faces and corners as well as inside it."""
    rng = np.random.default_rng(7)
    grid = GridSpec(origin=np.array([-1.0, 2.0, 0.5]), shape=(14, 11, 6), cell_size=0.1)
    state = np.where(rng.random(grid.shape) < 0.5, UNKNOWN, 0).astype(np.int8)
    flight = rng.random(grid.shape) < 0.8
    env = SimpleNamespace(scene=SimpleNamespace(grid=grid, flight_mask=flight),
                          team_map=SimpleNamespace(occupancy=SimpleNamespace(state=state)))
    labels = np.zeros(grid.shape, dtype=np.int32)
    labels[0:3, 0:2, 0:2] = 1  # the min corner
    labels[12:14, 9:11, 4:6] = 2  # the max corner
    labels[5:8, 4, 2:4] = 3  # inside
    labels[6, 0:11, 5] = 4  # from face to face
    six = ndimage.generate_binary_structure(3, 1)
    for target in range(1, 5):
        cells = np.flatnonzero(labels.reshape(-1) == target)
        for goal in (int(cells[0]), int(cells[-1])):
            whole = np.argwhere(ndimage.binary_dilation(labels == target, structure=six) & (state == UNKNOWN) & flight)
            goal_index = np.array(np.unravel_index(goal, grid.shape))
            close = np.linalg.norm(whole - goal_index, axis=1) * grid.cell_size <= 1.0
            chosen = whole[close] if close.any() else whole
            expected = grid.origin + (chosen.mean(axis=0) + 0.5) * grid.cell_size
            np.testing.assert_array_equal(FrontierPolicy().view_target(env, labels, target, goal), expected)


def test_grid_dijkstra_matches_scipy_on_a_random_volume_and_its_paths_are_shortest():
    rng = np.random.default_rng(3)
    free = rng.random((23, 17, 9)) < 0.7
    source = int(np.flatnonzero(free)[5])
    penalty = np.where(rng.random(free.shape) < 0.2, 3.0, 1.0)
    distance, predecessor = geodesic_distances(free, source, 0.1, penalty)
    np.testing.assert_allclose(distance, geodesic_distances_reference(free, source, 0.1, penalty))
    assert predecessor[source] == -1 and (predecessor[~np.isfinite(distance)] == -1).all()
    # Each reachable cell is reached from its predecessor over one edge of exactly the distance difference.
    reached = np.flatnonzero(np.isfinite(distance) & (predecessor >= 0))
    cell, previous = np.unravel_index(reached, free.shape), np.unravel_index(predecessor[reached], free.shape)
    offsets = np.abs(np.stack(cell) - np.stack(previous))
    assert offsets.max() == 1
    flat_penalty = penalty.reshape(-1)
    edge = 0.1 * np.sqrt(offsets.sum(0)) * 0.5 * (flat_penalty[reached] + flat_penalty[predecessor[reached]])
    np.testing.assert_allclose(distance[reached] - distance[predecessor[reached]], edge, atol=1e-9)


def test_oracle_visibility_test_matches_the_coverage_tracker():
    scene = parse_scene_spec(ONE_ROOM)[0].load()
    env = ReconstructionEnv(ONE_ROOM, SMALL)
    env.reset(seed=0, options={"scene_index": 0})
    extrinsics = extrinsic_matrices(env.poses)
    depths, _ = scene.renderer.render(env.camera, extrinsics, with_color=False)
    points = scene.gt_points[::7]
    ours = count_new_visible(points, depths, env.camera, extrinsics, 0.05).any(axis=0)
    tracker = CoverageTracker(points)
    tracker.update(depths, env.camera, extrinsics)
    agree = np.mean(ours == tracker.seen)
    assert ours.sum() > 100 and agree > 0.999  # only pixel-border rounding may differ


def test_a_deviation_gain_is_what_the_coverage_tracker_would_gain_from_each_view():
    env = ReconstructionEnv(ONE_ROOM, SMALL)
    env.reset(seed=0, options={"scene_index": 0})
    env.step({agent: 0 for agent in env.agents})

    def tracker_gain(pose):  # coverage points the tracker itself would gain from a view at `pose`
        tracker = copy.deepcopy(env.coverage)
        before = tracker.coverage()
        extrinsics = extrinsic_matrices(pose[None])
        depths, _ = env.scene.renderer.render(env.camera, extrinsics, with_color=False)
        tracker.update(depths, env.camera, extrinsics)
        return tracker.coverage() - before

    candidates = candidate_poses(env, env.poses[0])
    by_action = [tracker_gain(pose) for pose in candidates]
    best, worst = int(np.argmax(by_action)), int(np.argmin(by_action))
    expected = by_action[best] - by_action[worst]
    assert expected > 1.0  # some primitive sees much more than another
    # agent 0 takes the best view where the hint was the worst; agent 1 follows its hint
    gains = deviation_gains(env, np.array([best, 1]), np.array([worst, 1]), max_samples=10**9)
    assert gains[1] == 0.0 and abs(gains[0] - expected) < 0.05 * expected  # pixel-border rounding only

    # a forward move into the wall keeps the pose: its gain is the current view's
    start = env.poses[0].copy()
    start[3] = np.pi  # facing -x
    for x in np.linspace(start[0], env.scene.bounds[0][0], 40):
        env.poses[0] = [x, *start[1:]]
        if blocked_by_scene(env.scene, env.poses[:1, :3], candidate_poses(env, env.poses[0])[:1, :3],
                            env.config.agent_radius)[0]:
            break
    else:
        pytest.fail("no wall within reach along -x")
    yaw_left = candidate_poses(env, env.poses[0])[6]
    gains = deviation_gains(env, np.array([0, 1]), np.array([6, 1]), max_samples=10**9)
    expected = tracker_gain(env.poses[0]) - tracker_gain(yaw_left)
    assert abs(gains[0] - expected) <= 0.05 * abs(expected) + 1e-9


def test_greedy_and_frontier_beat_random_on_a_small_split():
    config = EnvConfig(num_agents=2, budget=20, sensor=SensorConfig(width=32, height=32),
                       observation=ObservationConfig(map_size=32))
    coverage = {}
    for method in ("random", "greedy", "frontier"):
        coverage[method] = np.mean([run_episode(method, parse_scene_spec(spec), config, seed)["coverage"]
                                    for spec in ("procedural:3:rooms=1", "procedural:4:rooms=2") for seed in (0, 1)])
    # Measured gaps are ~20 points at this size (T=20-30); assert a modest one.
    assert coverage["greedy"] >= coverage["random"] + 8, coverage
    assert coverage["frontier"] >= coverage["random"] + 8, coverage


def test_a_checkpoint_names_every_input_setting_the_evaluation_must_match(tmp_path):
    import re
    from pathlib import Path

    from colmar.baselines.learned import CheckpointPolicy
    from colmar.config import load_config
    from colmar.train.config import ExperimentConfig
    from colmar.train.trainer import Trainer

    ci = Path(__file__).resolve().parents[1] / "configs" / "ci.yaml"
    trainer = Trainer(load_config(ExperimentConfig, ci, ["tracking.wandb_mode=disabled", "env.stay_action=true",
                                                         "env.action_mask=true", "policy.action_masking=true"]),
                      tmp_path / "run")
    policy = CheckpointPolicy(str(trainer._save_checkpoint()), "ours")
    with pytest.raises(ColmarError) as error:
        policy.check_env_config(EnvConfig())  # the evaluation defaults: 64x64 depth and map, no stay action
    message = str(error.value)
    assert message.startswith(f"checkpoint {policy.path} was trained with other inputs")
    overrides = re.search(r"; add (.*) \(now", message).group(1).split()
    assert {"stay_action=true", "sensor.width=32", "observation.map_size=32", "action_mask=true"} <= set(overrides)
    policy.check_env_config(load_config(EnvConfig, None, overrides))  # the suggested overrides are all it takes


def test_greedy_compiled_ray_fan_matches_its_numpy_reference():
    from colmar.baselines.greedy import RayFan, candidate_poses

    env = ReconstructionEnv("procedural:3:rooms=1", EnvConfig(num_agents=2, budget=40))
    env.reset(seed=2)
    fan = RayFan(env.camera, env.scene.grid)
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(25):
        env.step({agent: int(rng.integers(10)) for agent in env.agents})
        for index in range(2):
            candidates = candidate_poses(env, env.poses[index])
            state = env.team_map.occupancy.state
            fast = fan.visible_unknown(state, candidates)
            reference = fan.visible_unknown_reference(state, candidates)
            assert all(np.array_equal(a, b) for a, b in zip(fast, reference))
            seen += sum(len(cells) for cells in fast)
    assert seen > 0
