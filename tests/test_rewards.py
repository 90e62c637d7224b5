"""Reward terms on constructed cases (DESIGN.md, Reward)."""

import numpy as np
import pytest

from colmar.env import rewards
from colmar.env.config import RewardConfig

CONFIG = RewardConfig()


def test_gained_pixels_need_a_one_voxel_margin():
    before = np.array([[[0.0, 2.0, 2.0, 2.0]]])
    after = np.array([[[1.5, 1.97, 1.9, 0.0]]])
    gained = rewards.gained_pixels(before, after, margin=0.05)
    # newly valid: gained; 3 cm nearer: TSDF jitter, not gained; 10 cm nearer: gained; lost: not gained
    np.testing.assert_array_equal(gained, [[[True, False, True, False]]])


def test_two_agents_seeing_the_same_new_region_each_get_half():
    gained = np.ones((1, 8, 8), dtype=bool)
    alone_gain = rewards.local_coverage_gain(gained)
    alone = rewards.unique_coverage_gain(alone_gain, np.array([False]), rewards.overlap_factors([np.arange(10)]),
                                         CONFIG)
    both_gain = rewards.local_coverage_gain(np.ones((2, 8, 8), dtype=bool))
    overlap = rewards.overlap_factors([np.arange(10), np.arange(10)])
    both = rewards.unique_coverage_gain(both_gain, np.array([False, False]), overlap, CONFIG)
    np.testing.assert_allclose(both, np.repeat(alone / 2, 2))
    plain = rewards.unique_coverage_gain(both_gain, np.array([False, False]), overlap,
                                         RewardConfig(unique_coverage=False))
    np.testing.assert_allclose(plain, np.repeat(alone, 2))  # the ablation does not divide


def test_overlap_is_mean_count_over_own_cells_and_one_without_gain():
    overlap = rewards.overlap_factors([np.array([1, 2, 3, 4]), np.array([3, 4, 4]), np.array([], dtype=int)])
    # agent 0: cells 1,2 seen once, 3,4 twice -> 1.5; agent 1: cells 3,4 twice each -> 2; agent 2 gained nothing -> 1
    np.testing.assert_allclose(overlap, [1.5, 2.0, 1.0])


def test_new_cell_bonus_is_shared_by_overlap():
    gain = rewards.unique_coverage_gain(np.array([0.0, 0.2]), np.array([True, True]), np.array([1.0, 2.0]), CONFIG)
    np.testing.assert_allclose(gain, [0.1, (0.2 + 0.1) / 2])


def test_team_bonus_is_normalised_by_live_agents_and_switchable():
    assert rewards.team_bonus(200, 4, CONFIG) == pytest.approx(0.5 * 2 / 4)
    assert rewards.team_bonus(200, 2, CONFIG) == pytest.approx(0.5 * 2 / 2)
    assert rewards.team_bonus(200, 2, RewardConfig(team_bonus=False)) == 0.0
    assert rewards.team_bonus(0, 0, CONFIG) == 0.0


def test_stagnation_fires_on_no_change_and_weak_motion_only():
    unchanged = np.array([True, False, False, False, False])
    displacement = np.array([0.0, 0.1, 0.1, 0.1, 1.0])
    gained_any = np.array([False, False, True, False, False])
    translated = np.array([True, True, True, False, True])
    penalty = rewards.stagnation_penalty(unchanged, displacement, gained_any, translated, CONFIG)
    # 0: pose unchanged; 1: weak translation without gain; 2: weak but gained; 3: turning in place; 4: real motion
    np.testing.assert_allclose(penalty, [0.05, 0.05, 0.0, 0.0, 0.0])


def test_collision_and_crowding_penalties():
    np.testing.assert_allclose(rewards.collision_penalty(np.array([True, False]), CONFIG), [0.2, 0.0])
    positions = np.array([[0.0, 0, 1], [0.5, 0, 1], [5.0, 0, 1]])
    np.testing.assert_allclose(rewards.crowding_penalty(positions, CONFIG), [0.05, 0.05, 0.0])
    assert rewards.crowding_penalty(positions[:1], CONFIG).tolist() == [0.0]


def test_penalty_switch_and_total():
    terms = rewards.combine_terms(np.array([0.3]), 0.1, np.array([0.05]), np.array([0.2]), np.array([0.1]),
                                  CONFIG)
    assert terms["total"][0] == pytest.approx(0.3 + 0.1 - 0.05 - 0.2 - 0.1)
    off = rewards.combine_terms(np.array([0.3]), 0.1, np.array([0.05]), np.array([0.2]), np.array([0.1]),
                                RewardConfig(penalties=False))
    assert off["total"][0] == pytest.approx(0.4)
    assert set(terms) == {"coverage", "team", "stagnation", "collision", "crowding", "total"}


def test_team_bonus_shares_split_each_new_cell_among_the_agents_that_hit_it():
    new = np.array([1, 2, 3, 7])
    hits = [np.array([1, 2, 5]), np.array([2, 3]), np.array([9])]
    shares = rewards.team_bonus_shares(new, hits, CONFIG)
    unit = CONFIG.w_team / CONFIG.team_cell_scale
    np.testing.assert_allclose(shares, [1.5 * unit, 1.5 * unit, 0.0])  # cell 7 was hit by no frame: nobody's
    # the team's total is what shared credit gives its three agents
    assert rewards.team_bonus_shares(new[:3], hits, CONFIG).sum() == pytest.approx(3 * rewards.team_bonus(3, 3, CONFIG))
    np.testing.assert_array_equal(rewards.team_bonus_shares(new, hits, RewardConfig(team_bonus=False)), 0.0)
    np.testing.assert_array_equal(rewards.team_bonus_shares(np.array([], dtype=np.int64), hits, CONFIG), 0.0)
