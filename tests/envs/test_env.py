"""The PettingZoo environment: API conformance, spaces, layouts and ecosystem wrappers."""

import json

import numpy as np
import pytest
import supersuit as ss
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import marjam
from marjam.sim.layout import observation_layout, state_layout

SHIPPED = marjam.shipped_scenarios()
INFO_KEYS = {"slot", "secrecy_rate", "secrecy_rate_unclipped", "secrecy_rate_per_eve", "rate_mu", "rate_eve",
             "power_w", "budget_left_w", "energy_j", "interference_w", "interference_dbm", "violations",
             "reward", "reward_terms", "eve_estimates", "vessel_attitude", "positions"}


def test_the_four_shipped_scenarios_exist():
    assert set(SHIPPED) >= {"approach", "retreat", "random_walk", "extended"}


@pytest.mark.parametrize("name", SHIPPED)
def test_parallel_api_test_passes(name):
    parallel_api_test(marjam.parallel_env(name, seed=0), num_cycles=120)


@pytest.mark.parametrize("name", SHIPPED)
def test_parallel_seed_test_passes(name):
    parallel_seed_test(lambda: marjam.parallel_env(name))


@pytest.mark.parametrize("name", SHIPPED)
def test_aec_api_test_passes(name):
    api_test(marjam.env(name, seed=0), num_cycles=120)


def test_agents_spaces_and_truncation_after_n_slots():
    env = marjam.parallel_env("extended", seed=0)
    assert env.possible_agents == ["alice", "bob_0", "bob_1", "bob_2"]
    assert env.action_space("bob_1").shape == (4,)
    assert env.observation_space("alice") is env.observation_space("alice")
    obs, infos = env.reset(seed=1)
    assert set(infos["alice"]) == {"positions"}
    steps = 0
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(
            {a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        assert len(set(rewards.values())) == 1  # one team reward
        assert not any(terminations.values())
    assert steps == 100 and all(truncations.values())


@pytest.mark.parametrize("name", ["approach", "extended"])
def test_observations_and_state_stay_inside_their_bounds(name):
    env = marjam.parallel_env(name, seed=0)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    while env.agents:
        for agent, o in obs.items():
            assert o.dtype == np.float32 and env.observation_space(agent).contains(o), agent
        assert env.state_space.contains(env.state())
        obs = env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})[0]


def test_observation_entries_hold_what_their_names_say():
    env = marjam.parallel_env("extended", seed=0)
    s = env.scenario
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(12):
        obs, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})
    info = infos["alice"]
    pos = info["positions"]
    p_max_w = s.constraints.p_max_mw * 1e-3
    for agent in env.agents:
        lay = observation_layout(s, agent)
        o = obs[agent]
        assert o[lay.index("slot_frac")] == pytest.approx(12 / 100)
        assert o[[lay.index(f"self.{k}_m") for k in "xyz"]] == pytest.approx(pos[agent], rel=1e-6)
        assert o[[lay.index(f"mu.{k}_m") for k in "xyz"]] == pytest.approx(pos["mu"], rel=1e-5, abs=1e-5)
        assert o[lay.index("self.budget_frac")] == pytest.approx(info["budget_left_w"][agent] / 0.4, rel=1e-5)
        assert o[lay.index("self.power_frac")] == pytest.approx(info["power_w"][agent] / p_max_w, rel=1e-5)
        for other in env.agents:
            if other != agent:
                assert o[[lay.index(f"{other}.{k}_m") for k in "xyz"]] == pytest.approx(pos[other], rel=1e-6)
        for m in range(3):
            last = f"eve_{m}.hist[9]"
            if o[lay.index(f"{last}.mask")] == 1.0:
                seen = o[[lay.index(f"{last}.{k}_m") for k in "xyz"]]
                assert np.abs(seen - pos[f"eve_{m}"]).max() < 6.0
                assert info["eve_estimates"][f"eve_{m}"] == pytest.approx(seen, rel=1e-6)
    alice = observation_layout(s, "alice")
    assert obs["alice"][alice.index("feedback.rate_mu")] == pytest.approx(info["rate_mu"], rel=1e-5)
    bob = observation_layout(s, "bob_0")
    assert obs["bob_0"][bob.index("alice.power_frac")] == pytest.approx(info["power_w"]["alice"] / p_max_w, rel=1e-5)
    excess = 10 * np.log10(info["interference_w"] / 10 ** ((-74 - 30) / 10))
    assert obs["bob_0"][bob.index("feedback.interference_excess_db")] == pytest.approx(excess, rel=1e-4)
    state = env.state()
    lay = state_layout(s)
    assert state[[lay.index(f"bob_2.{k}_m") for k in "xyz"]] == pytest.approx(pos["bob_2"], rel=1e-6)
    assert state[[lay.index(f"mu.{a}_rad") for a in ("roll", "pitch", "yaw")]] == pytest.approx(
        info["vessel_attitude"], rel=1e-5, abs=1e-6)
    assert len(lay) == env.state_space.shape[0]


def test_infos_hold_the_documented_metrics_for_every_agent_as_json():
    env = marjam.parallel_env("extended", seed=0)
    env.reset(seed=0)
    infos = env.step({a: np.zeros(4) for a in env.agents})[4]
    assert set(infos) == set(env.agents)
    for info in infos.values():
        assert set(info) == INFO_KEYS
        assert len(info["secrecy_rate_per_eve"]) == len(info["rate_eve"]) == 3
        assert set(info["power_w"]) == set(info["energy_j"]) == set(env.possible_agents)
        assert set(info["positions"]) == {*env.possible_agents, "eve_0", "eve_1", "eve_2", "mu"}
        assert set(info["violations"]) == {"rate", "interference"}
        assert set(info["reward_terms"]) == {"secrecy", "energy", "rate_penalty", "interference_penalty"}
        json.dumps(info, allow_nan=False)
    assert infos["alice"] == infos["bob_2"]


def test_reset_seed_wins_over_constructor_seed_which_wins_over_the_file_seed():
    def first_obs(env, **kwargs):
        return env.reset(**kwargs)[0]["alice"]

    file_seed = first_obs(marjam.parallel_env("approach"))  # the file says seed: 0
    assert np.array_equal(file_seed, first_obs(marjam.parallel_env("approach", seed=0)))
    assert not np.array_equal(file_seed, first_obs(marjam.parallel_env("approach", seed=9)))
    assert np.array_equal(first_obs(marjam.parallel_env("approach", seed=9)),
                          first_obs(marjam.parallel_env("approach", seed=1), seed=9))


def test_missing_or_misshapen_actions_are_refused_by_agent_name():
    env = marjam.parallel_env("approach", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="bob_0"):
        env.step({"alice": np.zeros(4)})
    with pytest.raises(ValueError, match="alice"):
        env.step({"alice": np.zeros(3), "bob_0": np.zeros(4)})


def test_supersuit_vector_env_steps_after_padding_and_agent_indicators():
    env = marjam.parallel_env("approach", seed=0)
    env = ss.pad_observations_v0(env)
    env = ss.agent_indicator_v0(env, type_only=False)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="gymnasium")
    obs, _ = vec.reset(seed=0)
    assert obs.shape[0] == 4  # 2 copies x 2 agents
    rewards, ends = [], []
    for _ in range(120):  # across an episode end
        obs, reward, terminations, truncations, _ = vec.step(np.stack([vec.action_space.sample() for _ in range(4)]))
        assert np.all(np.isfinite(obs)) and obs.shape[0] == 4 and not np.any(terminations)
        rewards.append(reward)
        ends.append(truncations)
    rewards, ends = np.array(rewards), np.array(ends)
    assert np.flatnonzero(ends.any(axis=1)).tolist() == [99] and ends[99].all()  # every row ends at slot 100
    np.testing.assert_array_equal(rewards[:, 0], rewards[:, 1])  # a copy's agents share the team reward
    np.testing.assert_array_equal(rewards[:, 2], rewards[:, 3])
    assert not np.array_equal(rewards[:, 0], rewards[:, 2])  # and each copy plays its own episode
