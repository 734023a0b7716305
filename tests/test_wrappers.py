"""The single-agent gymnasium view of the team, and its controllers under marjam's evaluation."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marjam
from marjam.evaluation import evaluate
from marjam.policies import HoverPolicy
from marjam.wrappers import JointActionPolicy, JointGymEnv


@pytest.mark.parametrize("scenario", ["approach", "extended"])
def test_the_joint_env_passes_gymnasiums_checker(scenario):
    check_env(JointGymEnv(scenario, seed=0), skip_render_check=True)


def test_the_joint_env_is_the_parallel_env_seen_whole():
    joint = JointGymEnv("extended")
    parallel = marjam.parallel_env("extended")
    state, _ = joint.reset(seed=4)
    parallel.reset(seed=4)
    np.testing.assert_array_equal(state, parallel.state())
    rng = np.random.default_rng(0)
    truncated, steps = False, 0
    while not truncated:
        action = rng.uniform(-1, 1, 16).astype(np.float32)
        state, reward, terminated, truncated, info = joint.step(action)
        _, rewards, _, truncations, _ = parallel.step(dict(zip(parallel.possible_agents, action.reshape(4, 4))))
        assert reward == rewards["alice"] and not terminated and truncated == truncations["alice"]
        np.testing.assert_array_equal(state, parallel.state())
        steps += 1
    assert steps == 100 and info["slot"] == 100


def test_a_joint_action_policy_is_evaluated_like_the_policy_it_mirrors():
    hover = HoverPolicy("approach")
    seen = []

    def hover_joint(states):
        seen.append(states.shape)
        return np.tile([0.0, 0.0, 0.0, hover.power_action], (len(states), 2))  # [B, 4 U], U = 2

    joint = evaluate("approach", JointActionPolicy(hover_joint, name="hover"), episodes=2, progress=False)
    assert joint == evaluate("approach", hover, episodes=2, progress=False)
    assert seen[0] == (2, marjam.parallel_env("approach").state_space.shape[0])  # global states, one per episode

