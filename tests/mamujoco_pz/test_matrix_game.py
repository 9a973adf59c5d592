"""Tests for the continuous matrix game (``mamujoco_pz.matrix_game``)."""

from __future__ import annotations

import math
import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from mamujoco_pz import matrix_game_v0
from mamujoco_pz.matrix_game import MatrixGameEnv, matrix_game_reward

AGENTS = ["agent_0", "agent_1"]
# The only warning the PettingZoo tests may raise: the spec asks for a (1,)
# observation, which api_test flags as "a single number".
ALLOWED_WARNINGS = {"Observation is a single number"}


def play(env: MatrixGameEnv, x, y):
    """Reset ``env`` and play the single step with actions ``x``, ``y``."""
    env.reset()
    return env.step({"agent_0": x, "agent_1": y})


def env_reward(x, y, **kwargs) -> float:
    # float64, not float32: the 1e-5 peak is sensitive to rounding of x - y
    _, rewards, *_ = play(MatrixGameEnv(**kwargs), np.array([x], np.float64), y)
    assert rewards["agent_0"] == rewards["agent_1"]
    return rewards["agent_0"]


def assert_only_allowed_warnings(record) -> None:
    messages = {str(w.message) for w in record}
    assert messages <= ALLOWED_WARNINGS, messages - ALLOWED_WARNINGS


# --------------------------------------------------------------------- rewards
PUBLISHED_POINTS = [
    # (x, y, hand-computed reward)
    (1.0, 1.0, -0.1 * 2 + 1.0 + 2.0),  # optimum: 2.8
    (0.0, 0.0, 0.0),  # decoy; not on the strip because x > 0 is strict
    # on the strip with x != y: |x - y| = 0.005 < 0.01, the 0.1 floor applies
    (0.5, 0.505, -0.1 * (0.25 + 0.505**2) + 0.1 + 1.005),
    # on the strip, close enough to the diagonal for the peak to exceed 0.1
    (0.3, 0.300001, -0.1 * (0.09 + 0.300001**2) + 1e-5 / (1e-6 + 1e-5) + 0.600001),
    # just off the strip: |x - y| = 0.02, only the penalty
    (0.5, 0.52, -0.1 * (0.25 + 0.52**2)),
    # negative actions on the diagonal: only the penalty
    (-0.5, -0.5, -0.05),
    # one negative action near the diagonal: only the penalty
    (-0.001, 0.001, -0.1 * 2e-6),
    (-1.0, 1.0, -0.2),
]

PAPER_POINTS = [
    (0.0, 0.0, 1.0),  # optimum under the formula as printed
    (1.0, 1.0, -0.2 + 1.0),
    (0.05, 0.0, -0.1 * 0.0025 + 1e-5 / (1e-5 + 0.05)),  # on the 0.1 strip
    (-0.5, -0.5, -0.05 + 1.0),  # negative actions count in this variant
    (0.5, 0.65, -0.1 * (0.25 + 0.65**2)),  # |x - y| = 0.15: off the strip
]


@pytest.mark.parametrize(("x", "y", "expected"), PUBLISHED_POINTS)
def test_published_reward_points(x, y, expected):
    assert matrix_game_reward(x, y) == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert env_reward(x, y) == pytest.approx(expected, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize(("x", "y", "expected"), PAPER_POINTS)
def test_paper_reward_points(x, y, expected):
    got = matrix_game_reward(x, y, variant="paper")
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert env_reward(x, y, variant="paper") == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_optimum_values_exact():
    assert env_reward(1.0, 1.0) == pytest.approx(2.8, abs=1e-12)
    assert env_reward(0.0, 0.0) == 0.0
    assert env_reward(0.0, 0.0, variant="paper") == 1.0


def test_reward_is_symmetric_and_shared():
    for x, y in [(0.2, 0.205), (0.7, -0.3), (0.9, 0.95)]:
        assert matrix_game_reward(x, y) == pytest.approx(matrix_game_reward(y, x))
    _, rewards, *_ = play(MatrixGameEnv(), 0.4, 0.403)
    assert rewards["agent_0"] == rewards["agent_1"]
    assert isinstance(rewards["agent_0"], float)


def test_default_strip_widths():
    # |x - y| = 0.05: on the paper's 0.1 strip, off the published 0.01 strip
    assert MatrixGameEnv().strip_width == 0.01
    assert MatrixGameEnv(variant="paper").strip_width == 0.1
    assert matrix_game_reward(0.5, 0.55) == pytest.approx(-0.1 * (0.25 + 0.3025))
    assert matrix_game_reward(0.5, 0.55, variant="paper") == pytest.approx(
        -0.1 * (0.25 + 0.3025) + 1e-5 / (1e-5 + 0.05)
    )


def test_custom_strip_width_and_strictness():
    # widened strip: |x - y| = 0.3 < 0.5 is on the strip
    expected = -0.1 * (0.04 + 0.25) + 0.1 + 0.7
    assert matrix_game_reward(0.2, 0.5, strip_width=0.5) == pytest.approx(expected)
    assert env_reward(0.2, 0.5, strip_width=0.5) == pytest.approx(expected, rel=1e-6)
    # |x - y| == strip_width exactly is off the strip (strict <)
    assert matrix_game_reward(0.5, 1.0, strip_width=0.5) == pytest.approx(-0.125)
    assert matrix_game_reward(0.5, 1.0, "paper", 0.5) == pytest.approx(-0.125)


def test_reward_function_vectorised():
    x = np.array([1.0, 0.0, -0.5])
    y = np.array([[1.0], [0.0]])
    r = matrix_game_reward(x, y)
    assert isinstance(r, np.ndarray) and r.shape == (2, 3) and r.dtype == np.float64
    for i in range(2):
        for j in range(3):
            assert r[i, j] == matrix_game_reward(float(x[j]), float(y[i, 0]))
    assert isinstance(matrix_game_reward(0.1, 0.1), float)


GRID = np.arange(-1000, 1001) / 1000.0  # exact 0.0 and +-1.0, step 0.001


def test_grid_search_published():
    xs, ys = np.meshgrid(GRID, GRID, indexing="ij")
    r = matrix_game_reward(xs, ys)
    i, j = np.unravel_index(np.argmax(r), r.shape)
    assert (GRID[i], GRID[j]) == (1.0, 1.0)
    assert r[i, j] == pytest.approx(2.8)
    # the unique maximiser
    assert np.count_nonzero(r >= r[i, j] - 1e-9) == 1
    # the decoy: off the strip the best is 0 at (0, 0)
    on_strip = (xs > 0) & (ys > 0) & (np.abs(xs - ys) < 0.01)
    off = np.where(on_strip, -np.inf, r)
    k, m = np.unravel_index(np.argmax(off), off.shape)
    assert (GRID[k], GRID[m]) == (0.0, 0.0)
    assert off[k, m] == 0.0


def test_grid_search_paper():
    xs, ys = np.meshgrid(GRID, GRID, indexing="ij")
    r = matrix_game_reward(xs, ys, variant="paper")
    i, j = np.unravel_index(np.argmax(r), r.shape)
    assert (GRID[i], GRID[j]) == (0.0, 0.0)
    assert r[i, j] == 1.0
    assert r[-1, -1] == pytest.approx(0.8)  # the far corner is not optimal


# -------------------------------------------------------------------- clipping
@pytest.mark.parametrize("variant", ["published", "paper"])
@pytest.mark.parametrize(
    ("raw", "clipped"),
    [
        ((5.0, 5.0), (1.0, 1.0)),
        ((-3.0, 2.0), (-1.0, 1.0)),
        ((1.5, 0.999), (1.0, 0.999)),
    ],
)
def test_out_of_range_actions_are_clipped(variant, raw, clipped):
    env = MatrixGameEnv(variant=variant)
    _, r_raw, _, _, info_raw = play(env, np.array([raw[0]]), raw[1])
    _, r_clip, _, _, info_clip = play(env, np.array([clipped[0]]), clipped[1])
    assert r_raw == r_clip
    assert info_raw == info_clip


def test_clipping_recovers_optimum_from_large_actions():
    assert env_reward(5.0, 5.0) == pytest.approx(2.8)
    assert env_reward(5, 1e9) == pytest.approx(2.8)  # int and huge float


# ------------------------------------------------------- episode semantics/api
def test_one_step_episode():
    env = MatrixGameEnv()
    obs, infos = env.reset(seed=3)
    assert env.agents == AGENTS and env.possible_agents == AGENTS
    assert set(obs) == set(infos) == set(AGENTS)
    for agent in AGENTS:
        assert obs[agent].dtype == np.float32
        np.testing.assert_array_equal(obs[agent], [1.0])
        assert env.observation_space(agent).contains(obs[agent])
    obs, rewards, terms, truncs, step_infos = env.step(
        {"agent_0": np.array([0.6], np.float32), "agent_1": np.float32(0.6)}
    )
    assert env.agents == []
    assert terms == {"agent_0": True, "agent_1": True}
    assert truncs == {"agent_0": False, "agent_1": False}
    assert all(type(v) is bool for v in [*terms.values(), *truncs.values()])
    assert set(obs) == set(rewards) == set(step_infos) == set(AGENTS)
    for agent in AGENTS:
        np.testing.assert_array_equal(obs[agent], [1.0])
        assert type(rewards[agent]) is float
    assert rewards["agent_0"] == rewards["agent_1"]
    with pytest.raises(ValueError, match=r"episode has ended.*call reset\(\)"):
        env.step({"agent_0": 0.0, "agent_1": 0.0})
    # reset starts a fresh episode
    env.reset()
    assert env.agents == AGENTS
    env.step({"agent_0": 0.0, "agent_1": 0.0})
    assert env.agents == []


def test_step_before_reset_raises():
    with pytest.raises(ValueError, match=r"call reset\(\)"):
        MatrixGameEnv().step({"agent_0": 0.0, "agent_1": 0.0})


def test_infos_same_keys_at_reset_and_step_and_sum_to_reward():
    env = MatrixGameEnv()
    _, reset_infos = env.reset()
    for agent in AGENTS:
        assert reset_infos[agent] == {
            "reward_penalty": 0.0,
            "reward_strip": 0.0,
            "on_strip": False,
        }
    for x, y, on in [(1.0, 1.0, True), (0.5, 0.52, False), (0.0, 0.0, False)]:
        _, rewards, _, _, infos = play(env, x, y)
        for agent in AGENTS:
            info = infos[agent]
            assert info.keys() == reset_infos[agent].keys()
            assert info["on_strip"] is on
            assert info["reward_penalty"] + info["reward_strip"] == rewards[agent]
            assert info["reward_penalty"] == pytest.approx(-0.1 * (x * x + y * y))


def test_spaces_are_cached_and_correct():
    env = MatrixGameEnv()
    for agent in AGENTS:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
        act = env.action_space(agent)
        assert act.shape == (1,) and act.dtype == np.float32
        assert act.low[0] == -1.0 and act.high[0] == 1.0
        assert env.observation_space(agent).shape == (1,)
        assert env.observation_space(agent).dtype == np.float32
    with pytest.raises(KeyError, match="unknown agent"):
        env.action_space("agent_2")


def test_state_matches_state_space():
    env = MatrixGameEnv()
    obs, _ = env.reset()
    state = env.state()
    assert state.shape == env.state_space.shape == (2,)
    assert state.dtype == env.state_space.dtype
    assert env.state_space.contains(state)
    np.testing.assert_array_equal(state, np.concatenate([obs[a] for a in AGENTS]))
    env.step({"agent_0": 0.0, "agent_1": 0.0})
    np.testing.assert_array_equal(env.state(), state)


def test_metadata_and_render():
    env = MatrixGameEnv()
    assert env.metadata == {
        "name": "matrix_game_v0",
        "render_modes": [],
        "is_parallelizable": True,
        "render_fps": 1,
    }
    assert env.render_mode is None
    assert env.render() is None
    env.close()


def test_observation_returned_is_a_copy():
    env = MatrixGameEnv()
    obs, _ = env.reset()
    obs["agent_0"][0] = 7.0
    obs2, _ = env.reset()
    np.testing.assert_array_equal(obs2["agent_0"], [1.0])


def test_parallel_api_test():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        parallel_api_test(MatrixGameEnv(), num_cycles=10)
        parallel_api_test(matrix_game_v0.parallel_env(variant="paper"), num_cycles=10)
    assert_only_allowed_warnings(record)


def test_parallel_seed_test():
    parallel_seed_test(lambda: matrix_game_v0.parallel_env(), num_cycles=10)


def test_aec_api_test():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        api_test(matrix_game_v0.env(), num_cycles=10)
        api_test(matrix_game_v0.env(variant="paper", strip_width=0.2), num_cycles=10)
    assert_only_allowed_warnings(record)


def test_aec_env_plays_one_step():
    aec = matrix_game_v0.env()
    aec.reset(seed=0)
    assert aec.agent_selection == "agent_0"
    aec.step(np.array([1.0], np.float32))
    aec.step(np.array([1.0], np.float32))
    assert aec.terminations == {"agent_0": True, "agent_1": True}
    assert aec.rewards["agent_0"] == aec.rewards["agent_1"] == pytest.approx(2.8)


def test_v0_module_exports():
    assert matrix_game_v0.parallel_env is MatrixGameEnv
    assert matrix_game_v0.raw_env is matrix_game_v0.parallel_env
    assert isinstance(matrix_game_v0.env().unwrapped, MatrixGameEnv)
    assert matrix_game_v0.env(variant="paper").unwrapped.strip_width == 0.1


@pytest.mark.parametrize(
    "kwargs", [{}, {"variant": "paper"}, {"variant": "published", "strip_width": 0.3}]
)
def test_pickle_round_trip(kwargs):
    env = MatrixGameEnv(**kwargs)
    env.reset()
    clone = pickle.loads(pickle.dumps(env))
    assert isinstance(clone, MatrixGameEnv)
    assert (clone.variant, clone.strip_width) == (env.variant, env.strip_width)
    for x, y in [(1.0, 1.0), (0.2, 0.4), (0.05, 0.0), (-0.3, 0.9)]:
        a = play(env, x, y)
        b = play(clone, x, y)
        assert a[1:] == b[1:]
        for agent in AGENTS:
            np.testing.assert_array_equal(a[0][agent], b[0][agent])


# ------------------------------------------------------------------ bad input
def test_missing_agent_action():
    env = MatrixGameEnv()
    env.reset()
    with pytest.raises(ValueError, match=r"missing action.*'agent_1'.*every live"):
        env.step({"agent_0": 0.0})
    # a failed step does not end the episode
    assert env.agents == AGENTS


def test_unknown_agent_action():
    env = MatrixGameEnv()
    env.reset()
    with pytest.raises(ValueError, match=r"unknown agent.*'agent_7'.*live agents"):
        env.step({"agent_0": 0.0, "agent_1": 0.0, "agent_7": 0.0})


def test_actions_not_a_mapping():
    env = MatrixGameEnv()
    env.reset()
    with pytest.raises(ValueError, match="dict mapping agent names"):
        env.step([0.0, 0.0])


@pytest.mark.parametrize(
    ("bad", "pattern"),
    [
        (np.zeros(2), r"'agent_1'.*shape \(2,\).*expected .*shape \(1,\)"),
        (np.zeros((1, 1)), r"'agent_1'.*shape \(1, 1\).*shape \(1,\)"),
        (np.zeros(0), r"'agent_1'.*shape \(0,\)"),
        ("0.5", r"'agent_1'.*non-numeric dtype.*expected"),
        (None, r"'agent_1'.*non-numeric dtype"),
        (True, r"'agent_1'.*non-numeric dtype bool"),
        (np.array([1 + 0j]), r"'agent_1'.*non-numeric dtype complex"),
        ([[0.1], [0.2, 0.3]], r"'agent_1'.*could not be converted"),
        (np.array([np.nan]), r"'agent_1'.*not finite \(nan\).*expected"),
        (np.inf, r"'agent_1'.*not finite \(inf\)"),
        (np.array([-np.inf], np.float32), r"'agent_1'.*not finite \(-inf\)"),
    ],
)
def test_bad_action_values(bad, pattern):
    env = MatrixGameEnv()
    env.reset()
    with pytest.raises(ValueError, match=pattern):
        env.step({"agent_0": np.zeros(1, np.float32), "agent_1": bad})
    assert env.agents == AGENTS


def test_bad_action_names_the_right_agent():
    env = MatrixGameEnv()
    env.reset()
    with pytest.raises(ValueError, match=r"agent 'agent_0'.*not finite"):
        env.step({"agent_0": math.nan, "agent_1": 0.0})


@pytest.mark.parametrize(
    "good", [0.5, 1, np.float32(0.5), np.array(0.5), np.array([1], np.int64), [0.5]]
)
def test_accepted_action_forms(good):
    env = MatrixGameEnv()
    env.reset()
    _, rewards, *_ = env.step({"agent_0": good, "agent_1": good})
    assert rewards["agent_0"] == pytest.approx(
        matrix_game_reward(float(np.asarray(good).reshape(())), float(np.asarray(good).reshape(())))
    )


def test_unknown_variant():
    with pytest.raises(ValueError, match=r"unknown variant 'foo'.*'published'.*'paper'"):
        MatrixGameEnv(variant="foo")
    with pytest.raises(ValueError, match=r"unknown variant 'foo'.*'published'"):
        matrix_game_reward(0.0, 0.0, variant="foo")
    with pytest.raises(ValueError, match="unknown variant"):
        matrix_game_v0.env(variant="Published")


@pytest.mark.parametrize("width", [0.0, -0.1, math.nan, math.inf, -math.inf])
def test_bad_strip_width(width):
    with pytest.raises(ValueError, match=r"strip_width must be a positive finite"):
        MatrixGameEnv(strip_width=width)
    with pytest.raises(ValueError, match=r"strip_width must be a positive finite"):
        MatrixGameEnv(variant="paper", strip_width=width)
    with pytest.raises(ValueError, match=r"strip_width must be a positive finite"):
        matrix_game_reward(0.0, 0.0, strip_width=width)


@pytest.mark.parametrize("width", ["0.1", True, [0.1]])
def test_non_numeric_strip_width(width):
    with pytest.raises(ValueError, match=r"strip_width must be a positive finite"):
        MatrixGameEnv(strip_width=width)


def test_bad_render_mode():
    with pytest.raises(ValueError, match=r"render_mode 'human'.*only render_mode=None"):
        MatrixGameEnv(render_mode="human")
