"""The multi-agent reconstruction environment against PettingZoo's checks and DESIGN.md's step semantics."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test
from scipy.spatial import cKDTree

from colmar.env import EnvConfig, ReconstructionEnv
from colmar.env.batched import BatchedEnvs
from colmar.env.collision import blocked_by_scene, resolve_moves
from colmar.env.config import ObservationConfig, RewardConfig, SensorConfig
from colmar.env.primitives import apply_primitives
from colmar.errors import ConfigError
from colmar.mapping.occupancy import frontier_mask
from colmar.scenes.procedural import eval_seeds
from colmar.scenes.spec import parse_scene_spec
from tests.conftest import shared_scene

SMALL = EnvConfig(num_agents=2, budget=12, sensor=SensorConfig(width=32, height=32),
                  observation=ObservationConfig(map_size=32))
ONE_ROOM = "procedural:3:rooms=1"
TWO_ROOMS = "procedural:3:rooms=2"


def test_pettingzoo_parallel_api():
    parallel_api_test(ReconstructionEnv(ONE_ROOM, SMALL), num_cycles=30)


def test_pettingzoo_parallel_seed():
    parallel_seed_test(lambda: ReconstructionEnv(ONE_ROOM, SMALL), num_cycles=8)


def test_episode_runs_to_budget_with_reported_terms_and_monotone_coverage():
    env = ReconstructionEnv(ONE_ROOM, SMALL)
    observations, _ = env.reset(seed=1)
    assert set(observations) == {"agent_0", "agent_1"}
    assert observations["agent_0"]["spatial"].shape == (11, 32, 32)
    rng = np.random.default_rng(0)
    coverages, steps = [], 0
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step({a: int(rng.integers(10)) for a in env.agents})
        steps += 1
        info = infos["agent_0"]
        assert set(info["reward_terms"]) == {"coverage", "team", "stagnation", "collision", "crowding"}
        assert rewards["agent_0"] == pytest.approx(sum(info["reward_terms"].values()))
        coverages.append(info["coverage"])
        team_map = env.team_map  # its frontier is updated around the changed cells only
        np.testing.assert_array_equal(team_map.frontier, frontier_mask(team_map.occupancy.state, env.scene.flight_mask,
                                                                       SMALL.map.min_frontier_cluster))
        for space_key, value in observations["agent_1"].items():
            assert env.observation_space("agent_1")[space_key].contains(value)
    assert steps == SMALL.budget and all(truncations.values()) and not any(terminations.values())
    assert np.all(np.diff(coverages) >= 0) and coverages[-1] > 0
    metrics = env.episode_metrics()
    assert {"coverage", "coverage_all", "accuracy", "chamfer_cm", "collision_rate"} <= metrics.keys()
    assert 0 <= metrics["accuracy"] <= 100 and 0 <= metrics["collision_rate"] <= 1


def test_move_resolution_does_not_depend_on_agent_order():
    scene = parse_scene_spec(ONE_ROOM)[0].load()
    rng = np.random.default_rng(3)
    for _ in range(20):
        starts = scene.sample_start_poses(4, rng, min_separation=0.31)
        actions = rng.integers(0, 6, size=4)
        proposals = apply_primitives(starts, actions, 0.25, np.deg2rad(15), np.deg2rad(45))
        blocked = resolve_moves(scene, starts[:, :3], proposals[:, :3], 0.15)
        order = rng.permutation(4)
        permuted = resolve_moves(scene, starts[order, :3], proposals[order, :3], 0.15)
        np.testing.assert_array_equal(blocked[order], permuted)


def test_teammates_moving_into_each_other_are_both_blocked():
    scene = parse_scene_spec(ONE_ROOM)[0].load()
    start = scene.sample_start_poses(1, np.random.default_rng(0))[0]
    # two agents 0.5 m apart on the x axis, facing each other, both step forward
    for offset in (np.array([0.25, 0, 0]), np.array([0, 0.25, 0])):
        a = start[:3] - offset
        b = start[:3] + offset
        if scene.in_flight_volume(np.array([a, b])).all():
            starts = np.array([a, b])
            proposals = np.array([start[:3] - offset / 5, start[:3] + offset / 5])
            assert resolve_moves(scene, starts, proposals, 0.15).tolist() == [True, True]
            return
    pytest.fail("no free spot found for the constructed case")


def _random_walk_never_enters_geometry(scene, steps: int, agents: int, seed: int) -> int:
    """Primitives + move resolution for `steps` team steps; checked against GT surface samples (not Open3D)."""
    rng = np.random.default_rng(seed)
    poses = scene.sample_start_poses(agents, rng)
    surface = cKDTree(scene.gt_points)
    spacing = np.sqrt(scene.mesh.area / len(scene.gt_points))  # typical distance between samples
    blocked_total = 0
    visited = []
    for _ in range(steps // agents):
        proposals = apply_primitives(poses, rng.integers(0, 10, size=agents), 0.25, np.deg2rad(15), np.deg2rad(45))
        blocked = resolve_moves(scene, poses[:, :3], proposals[:, :3], 0.15)
        poses = np.where(blocked[:, None], poses, proposals)
        blocked_total += int(blocked.sum())
        visited.append(poses[:, :3].copy())
    positions = np.concatenate(visited)
    distance, _ = surface.query(positions)
    assert distance.min() >= 0.15 - 2 * spacing, "an agent came within r of the surface"
    lo, hi = scene.bounds
    assert ((positions > lo) & (positions < hi)).all(), "an agent left the scene bounds"
    return blocked_total


@pytest.mark.parametrize("seed", eval_seeds(3))
def test_ten_thousand_random_steps_stay_out_of_geometry_procedural(seed):
    scene = parse_scene_spec(f"procedural:{seed}")[0].load()
    assert _random_walk_never_enters_geometry(scene, 10_000, 4, seed) > 0  # collisions happened and were blocked


@pytest.mark.shared
@pytest.mark.parametrize("name", ["living-room.ply", "bathroom.ply"])
def test_ten_thousand_random_steps_stay_out_of_geometry_shared(name):
    scene = parse_scene_spec(str(shared_scene(name)), up_axis="y")[0].load()
    assert _random_walk_never_enters_geometry(scene, 10_000, 4, 0) > 0


def test_ego_crop_shows_what_is_ahead_at_the_top():
    env = ReconstructionEnv(ONE_ROOM, SMALL)
    env.reset(seed=0)
    top = np.zeros(env.scene.grid.shape[:2], dtype=np.uint8)
    pose = env.poses[:1].copy()
    cell = env.scene.grid.world_to_index(pose[:, :3])[0]
    for yaw, (dx, dy) in [(0.0, (1, 0)), (np.pi / 2, (0, 1)), (np.pi, (-1, 0))]:
        top[:] = 0
        # an occupied strip 1 m ahead of the agent along its heading
        ahead = cell[:2] + np.array([dx, dy]) * 10
        top[ahead[0] - 1:ahead[0] + 2, ahead[1] - 1:ahead[1] + 2] = 3
        pose[0, 3] = yaw
        crop = env.builder.ego_crops(top, pose)[0]
        rows, cols = np.nonzero(crop == 3)
        size = SMALL.observation.map_size
        assert rows.max() < size / 2 and abs(cols.mean() - (size - 1) / 2) < 1.5


def test_batched_envs_reset_in_the_same_step_and_keep_final_observation():
    envs = [ReconstructionEnv(ONE_ROOM, SMALL), ReconstructionEnv("procedural:4:rooms=2", SMALL)]
    batch = BatchedEnvs(envs, base_seed=7, worker_index=1)
    observations = batch.reset()
    assert observations["spatial"].shape == (4, 11, 32, 32)
    ended = []
    rng = np.random.default_rng(0)
    for step in range(SMALL.budget + 2):
        result = batch.step(rng.integers(0, 10, size=(2, 2)))
        assert result.rewards.shape == (2, 2) and result.reward_terms.shape == (2, 2, 5)
        for slot in result.final_observations:
            assert result.truncated[slot].all()
            assert result.final_observations[slot]["spatial"].shape == (2, 11, 32, 32)
            ended.append((step, slot))
        assert all(env.agents for env in envs)  # every slot is live again after the step
    assert {slot for _, slot in ended} == {0, 1}
    assert len({step for step, _ in ended}) == 2  # staggered: the slots do not end on the same step
    assert batch.episode_counts == [2, 2]


def test_action_mask_marks_translations_that_would_collide():
    config = EnvConfig(num_agents=2, budget=12, sensor=SensorConfig(width=32, height=32),
                       observation=ObservationConfig(map_size=32), action_mask=True)
    env = ReconstructionEnv(ONE_ROOM, config)
    observations, _ = env.reset(seed=0)
    assert env.observation_space("agent_0").contains(observations["agent_0"])
    rng = np.random.default_rng(0)
    masked_seen = False
    for _ in range(10):
        masks = np.stack([observations[a]["action_mask"] for a in env.agents])
        assert (masks[:, 6:] == 1).all()  # turning is never blocked
        masked_seen |= bool((masks == 0).any())
        # a masked translation is blocked by the scene, or heads into a teammate that may have moved away
        actions = {a: int(rng.integers(10)) for a in env.agents}
        before = env.poses.copy()
        scene_blocked = blocked_by_scene(env.scene, before[:, :3], apply_primitives(
            before, np.array(list(actions.values())), config.translation_step, np.deg2rad(config.rotation_step_deg),
            np.deg2rad(config.max_pitch_deg))[:, :3], config.agent_radius)
        observations, _, _, _, infos = env.step(actions)
        for i, agent in enumerate(actions):
            if masks[i, actions[agent]] == 0 and scene_blocked[i]:
                assert infos[agent]["blocked"] and np.allclose(env.poses[i], before[i])
    # walk one agent into a wall: its forward move ends up masked
    env.reset(seed=0)
    for _ in range(40):
        if env.action_masks()[0, 0] == 0:
            break
        env.step({"agent_0": 0, "agent_1": 6})
    assert env.action_masks()[0, 0] == 0


def test_action_mask_keeps_agents_from_pushing_into_each_other():
    config = EnvConfig(num_agents=2, budget=12, sensor=SensorConfig(width=32, height=32),
                       observation=ObservationConfig(map_size=32), action_mask=True)
    env = ReconstructionEnv(ONE_ROOM, config)
    env.reset(seed=0)

    def moved(poses, action):
        return apply_primitives(poses, np.full(len(poses), action), config.translation_step,
                                np.deg2rad(config.rotation_step_deg), np.deg2rad(config.max_pitch_deg))

    # agent 1 two steps ahead of agent 0, facing the same way, in free space (turn agent 0 until it is)
    for _ in range(8):
        ahead = moved(moved(env.poses[:1], 0), 0)
        paths = np.concatenate([moved(env.poses[:1], 0), moved(env.poses[:1], 1), moved(ahead, 1)])[:, :3]
        starts = np.concatenate([env.poses[:1, :3], env.poses[:1, :3], ahead[:, :3]])
        if not blocked_by_scene(env.scene, starts, paths, config.agent_radius).any():
            break
        env.poses[0] = moved(env.poses[:1], 6)[0]
    env.poses[1] = ahead[0]
    masks = env.action_masks()
    # forward would end one step (< 2r) from agent 1, backward keeps away; agent 1 backing up is masked too
    assert masks[0, 0] == 0 and masks[0, 1] == 1 and masks[1, 1] == 0
    _, _, _, _, infos = env.step({"agent_0": 0, "agent_1": 6})  # taken anyway, it is blocked
    assert infos["agent_0"]["blocked"]


def _trace(env, scene_index: int, seed: int, steps: int) -> list:
    """Everything an episode shows the learner and the tables: observations, rewards, infos, metrics."""
    observations, _ = env.reset(seed=seed, options={"scene_index": scene_index})
    trace = [observations]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        trace.append(env.step({a: int(rng.integers(10)) for a in env.agents}))
    trace.append(env.episode_metrics())
    return trace


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


def test_reset_into_a_cached_scene_matches_a_fresh_env():
    scenes = parse_scene_spec("procedural:3:rooms=1") + parse_scene_spec("procedural:5:rooms=1")
    reused = ReconstructionEnv(scenes, SMALL)
    _trace(reused, 0, seed=7, steps=5)
    _trace(reused, 1, seed=8, steps=5)  # another scene in between: the TSDF is shared, the rest kept per scene
    again = _trace(reused, 0, seed=9, steps=6)
    assert len(reused._scene_cache) == 2
    _assert_same(again, _trace(ReconstructionEnv(scenes, SMALL), 0, seed=9, steps=6))


def test_scenes_in_memory_bounds_the_per_env_scene_cache():
    scenes = parse_scene_spec("procedural:3:rooms=1") + parse_scene_spec("procedural:5:rooms=1")
    env = ReconstructionEnv(scenes, EnvConfig(**{**SMALL.__dict__, "scenes_in_memory": 1}))
    env.reset(seed=0, options={"scene_index": 0})
    env.reset(seed=0, options={"scene_index": 1})
    assert [source.name for source in env._scene_cache] == [scenes[1].name]


def test_preload_scenes_builds_each_scene_once_and_keeps_the_current_one():
    scenes = parse_scene_spec("procedural:3:rooms=1") + parse_scene_spec("procedural:5:rooms=1")
    env = ReconstructionEnv(scenes, SMALL)
    env.reset(seed=0, options={"scene_index": 1})
    current = env.scene
    assert len(env.preload_scenes()) == 2
    assert env.scene is current and set(env._scene_cache) == set(scenes)


def test_following_the_frontier_hint_replays_the_frontier_baseline():
    from colmar.baselines import make_policy
    from colmar.baselines.hints import PlannerHints

    batch = BatchedEnvs([ReconstructionEnv(ONE_ROOM, SMALL)], base_seed=3,
                        planners=[PlannerHints("frontier")])
    observations = batch.reset()
    env = ReconstructionEnv(ONE_ROOM, SMALL)
    reference_observations, _ = env.reset(seed=batch.episode_seeds[0])
    frontier = make_policy("frontier")
    frontier.reset(env, batch.episode_seeds[0])
    for _ in range(SMALL.budget - 1):
        hint = observations["hint"]
        assert hint.shape == (2, 10) and (hint.sum(1) == 1).all()
        expected = frontier.act(env, reference_observations)
        assert hint.argmax(1).tolist() == [expected[agent] for agent in env.agents]
        reference_observations, *_ = env.step(expected)
        observations = batch.step(hint.argmax(1)).observations
    np.testing.assert_array_equal(batch.envs[0].poses, env.poses)


def test_view_gains_are_the_greedy_planners_counts_of_each_primitive():
    """policy.view_gains: per agent and primitive, log1p(n) / 10 and n / max n, n being exactly the unknown cells
    the greedy planner's ray fan would count for the view after that primitive (no teammate's claims)."""
    from colmar.baselines.greedy import GreedyPolicy, candidate_poses
    from colmar.baselines.hints import PlannerHints

    batch = BatchedEnvs([ReconstructionEnv(ONE_ROOM, SMALL)], base_seed=3, planners=[PlannerHints("none", True)])
    observations = batch.reset()
    assert "hint" not in observations
    env = batch.envs[0]
    greedy = GreedyPolicy()
    greedy.reset(env, 0)
    for step in range(3):
        gains = observations["view_gains"]
        assert gains.shape == (2, 10, 2) and gains.dtype == np.float32
        for index in range(2):
            counts, _ = greedy.gains(env, candidate_poses(env, env.poses[index]), np.zeros(env.scene.grid.num_cells, bool))
            np.testing.assert_allclose(gains[index, :, 0], np.log1p(counts) / 10.0, rtol=1e-6)
            np.testing.assert_allclose(gains[index, :, 1], counts / counts.max(), rtol=1e-6)
            assert counts.max() > 0 and counts.min() < counts.max()  # the views differ in what they would see
        observations = batch.step(np.array([step % 10, 9 - step % 10])).observations


def test_always_taking_the_planners_own_goal_replays_the_frontier_baseline():
    """policy.actions: frontier-goals with action 0 at every decision is the frontier planner itself (one agent:
    no teammate's goal changes between the observation's ranking and the step)."""
    from colmar.baselines import make_policy
    from colmar.baselines.hints import FrontierGoals

    config = EnvConfig(**{**SMALL.__dict__, "num_agents": 1, "budget": 80})
    batch = BatchedEnvs([ReconstructionEnv(TWO_ROOMS, config)], base_seed=3, planners=[FrontierGoals(4)])
    observations = batch.reset()
    env = ReconstructionEnv(TWO_ROOMS, config)
    env.reset(seed=batch.episode_seeds[0])
    frontier = make_policy("frontier")
    frontier.reset(env, batch.episode_seeds[0])
    decisions = 0
    for _ in range(config.budget - 1):
        mask = observations["goal_mask"]
        assert mask.shape == (1, 4) and mask[0, 0] == 1
        decisions += int(mask.sum() > 1)
        env.step(frontier.act(env, None))
        observations = batch.step(np.zeros(1, np.int64)).observations
        np.testing.assert_array_equal(batch.envs[0].poses, env.poses)
    assert decisions >= 3  # several real choices were on offer and the planner's own was taken


def test_a_chosen_goal_is_the_one_the_agent_heads_for():
    from colmar.baselines.hints import GOAL_FEATURES, FrontierGoals

    env = ReconstructionEnv(ONE_ROOM, SMALL)
    env.reset(seed=5)
    goals = FrontierGoals(4)
    goals.reset(env, 5)
    planned = goals.observe(env)
    for _ in range(SMALL.budget - 1):  # on to agent 0's first decision between several clusters
        if planned["goal_mask"][0].sum() >= 2:
            break
        env.step(dict(zip(env.agents, goals.primitives(env, np.zeros(2, np.int64)).tolist())))
        planned = goals.observe(env)
    features, mask = planned["goal_features"], planned["goal_mask"]
    assert features.shape == (2, 4, GOAL_FEATURES) and mask.shape == (2, 4)
    assert mask[0].sum() >= 2, "agent 0 chose between several clusters within the episode"
    np.testing.assert_array_equal(features[0, :, 0], mask[0])  # at a decision the first feature says valid
    assert features[0, 0, 1] == pytest.approx(1.0)  # utilities relative to the planner's own choice
    ranking = goals._rankings[0]
    last = int(mask[0].sum()) - 1
    with pytest.raises(ValueError, match="chose goal 4 of"):
        goals.primitives(env, np.array([4, 0]))
    goals.primitives(env, np.array([last, 0]))
    assert goals.planner.goal(0) == ranking.nearest[ranking.targets[last]]
    assert ranking.targets[last] != ranking.targets[0]


def test_the_gt_goal_chooser_takes_the_candidate_whose_goal_view_sees_most():
    from colmar.baselines.hints import FrontierGoals
    from colmar.baselines.oracle import goal_view_choices, newly_visible, unseen_samples

    config = EnvConfig(**{**SMALL.__dict__, "num_agents": 1, "budget": 40})
    env = ReconstructionEnv(TWO_ROOMS, config)
    env.reset(seed=2)
    goals = FrontierGoals(4)
    goals.reset(env, 2)
    chosen = []
    for _ in range(config.budget - 1):
        goals.observe(env)
        choice = goal_view_choices(env, goals)
        views = goals.candidate_views(env)
        if 0 in views and len(views[0]) > 1:
            points, _ = unseen_samples(env.coverage, 30_000)
            counts = newly_visible(env, views[0], points).sum(axis=1)
            assert counts[choice[0]] == counts.max()
            chosen.append(int(choice[0]))
        else:
            assert choice[0] == 0  # no decision: keep going
        env.step(dict(zip(env.agents, goals.primitives(env, choice).tolist())))
    assert chosen and any(chosen), "several decisions, and the GT chooser left the planner's goal at least once"


def test_a_coarser_gain_grid_keeps_the_rewards_and_changes_nothing_else():
    """reward.gain_stride renders d_before/d_after on a coarser grid: the same moves give the same poses and
    observations, and coverage terms within a few hundredths of the exact (stride 1) ones."""
    actions = np.random.default_rng(4).integers(10, size=(30, 2))
    traces = {}
    for stride in (1, 2):
        config = EnvConfig(num_agents=2, budget=30, reward=RewardConfig(gain_stride=stride))
        env = ReconstructionEnv(ONE_ROOM, config)
        observations, _ = env.reset(seed=2)
        terms, spatial = [], []
        for step_actions in actions:
            observations, _, _, _, infos = env.step(dict(zip(env.agents, map(int, step_actions))))
            terms.append([infos[agent]["reward_terms"]["coverage"] for agent in infos])
            spatial.append(observations["agent_0"]["spatial"])
        traces[stride] = np.array(terms), np.array(spatial), env.episode_metrics()["coverage"]
    exact, coarse = traces[1], traces[2]
    np.testing.assert_array_equal(exact[1], coarse[1])
    assert exact[2] == coarse[2]
    assert exact[0].sum() > 0.5  # the moves did gain something
    assert np.abs(exact[0] - coarse[0]).mean() < 0.02
    assert np.corrcoef(exact[0].ravel(), coarse[0].ravel())[0, 1] > 0.95


def test_a_gain_stride_that_does_not_divide_the_sensor_is_a_config_error():
    config = EnvConfig(sensor=SensorConfig(width=66, height=64), reward=RewardConfig(gain_stride=4))
    with pytest.raises(ConfigError, match="env.reward.gain_stride: 4 does not divide the sensor's 66x64"):
        ReconstructionEnv(ONE_ROOM, config)


def _teammate_behind(config: EnvConfig, seed: int) -> ReconstructionEnv:
    """A 2-agent env with agent 1 half a metre behind agent 0, facing the same way: they see nearly the same."""
    env = ReconstructionEnv(ONE_ROOM, config)
    env.reset(seed=seed)

    def moved(poses, action):
        return apply_primitives(poses, np.full(len(poses), action), config.translation_step,
                                np.deg2rad(config.rotation_step_deg), np.deg2rad(config.max_pitch_deg))

    for _ in range(24):
        behind = moved(moved(env.poses[:1], 1), 1)
        if not blocked_by_scene(env.scene, env.poses[:1, :3], behind[:, :3], config.agent_radius).any():
            break
        env.poses[0] = moved(env.poses[:1], 6)[0]
    env.poses[1] = behind[0]
    return env


def test_marginal_credit_gives_a_follower_only_what_its_own_frame_adds():
    """Two agents turning together, one behind the other: the front one's view is nearly inside the rear one's.
    Shared credit gives both the pixels their views gained; marginal credit gives a pixel to whoever fused it first
    (agent 0 at step 0, agent 1 at step 1), so the front agent fusing second gains little."""
    gained = {}
    for credit in ("shared", "marginal"):
        env = _teammate_behind(EnvConfig(num_agents=2, budget=4, reward=RewardConfig(credit=credit)), seed=3)
        steps = [env.step({"agent_0": 6, "agent_1": 6})[4] for _ in range(2)]
        gained[credit] = np.array([[infos[agent]["gained_pixels"] for agent in ("agent_0", "agent_1")]
                                   for infos in steps])
    shared, marginal = gained["shared"], gained["marginal"]
    assert (shared > 200).all()  # both agents' views gain under shared credit
    assert marginal[1, 0] < 0.5 * shared[1, 0]  # the front agent, fusing after the one behind it
    assert marginal[0, 1] < 0.9 * shared[0, 1]  # the rear one, fusing second, loses what the front one added
    assert abs(marginal[0, 0] - shared[0, 0]) < 0.05 * shared[0, 0]  # fusing first, about what shared credit shows


def test_marginal_credit_moves_credit_between_agents_and_changes_nothing_else():
    """The same moves give the same poses, observations and coverage; the team bonus is redistributed, its total
    kept. With one agent, both credits are the same reward."""
    actions = np.random.default_rng(5).integers(10, size=(20, 2))
    traces = {}
    for agents in (1, 2):
        for credit in ("shared", "marginal"):
            env = ReconstructionEnv(ONE_ROOM, EnvConfig(num_agents=agents, budget=20,
                                                        reward=RewardConfig(credit=credit)))
            observations, _ = env.reset(seed=2)
            team, rewards, spatial = [], [], []
            for step_actions in actions:
                observations, reward, _, _, infos = env.step(dict(zip(env.agents, map(int, step_actions))))
                team.append([infos[agent]["reward_terms"]["team"] for agent in infos])
                rewards.append(list(reward.values()))
                spatial.append(observations["agent_0"]["spatial"])
            traces[agents, credit] = (np.array(team), np.array(rewards), np.array(spatial),
                                      env.episode_metrics()["coverage"])
    np.testing.assert_array_equal(traces[1, "shared"][1], traces[1, "marginal"][1])
    shared, marginal = traces[2, "shared"], traces[2, "marginal"]
    np.testing.assert_array_equal(shared[2], marginal[2])
    assert shared[3] == marginal[3]
    np.testing.assert_allclose(shared[0].sum(axis=1), marginal[0].sum(axis=1), atol=1e-9)
    assert shared[0].sum() > 0.5 and not np.allclose(shared[0], marginal[0])  # gained, and split otherwise
