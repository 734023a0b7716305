"""The Eve estimate as a transform over the simulator's outputs: the PettingZoo wrapper, and the
estimates an evaluation records, taken from the transform (no policy hook)."""

import numpy as np
import pytest
import torch
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import marjam
from marjam.episodes import ESTIMATE_KINDS, HELD, OBSERVED, PREDICTED, EpisodeRecorder
from marjam.evaluation import evaluate
from marjam.learning import LearnedPolicy
from marjam.learning.inputs import NetworkInputs
from marjam.learning.predictor import (
    EveEstimateTransform,
    EveEstimateWrapper,
    EvePredictor,
    train_predictor,
)
from marjam.policies import HoverPolicy, Policy
from marjam.scenario import load_scenario
from marjam.sim.layout import eve_names


def untrained(scenario, seed=0):
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return EvePredictor(scenario)


@pytest.fixture(scope="module")
def predictor():
    return train_predictor("approach", episodes=4, epochs=1, seed=0)


@pytest.mark.parametrize("name", ["approach", "extended"])
def test_the_wrapped_environment_passes_the_pettingzoo_api_test(name):
    s = load_scenario(name)
    parallel_api_test(EveEstimateWrapper(marjam.parallel_env(s, seed=0), untrained(s)), num_cycles=120)


def test_the_wrapped_environment_passes_the_seed_and_aec_api_tests():
    s = load_scenario("approach")
    parallel_seed_test(lambda: EveEstimateWrapper(marjam.parallel_env(s), untrained(s)))
    api_test(parallel_to_aec(EveEstimateWrapper(marjam.parallel_env(s, seed=0), untrained(s))), num_cycles=120)


def test_spaces_and_layouts_are_the_transforms():
    s = load_scenario("extended")
    env = EveEstimateWrapper(marjam.parallel_env(s, seed=0), untrained(s))
    transform = env.transform
    raw = marjam.parallel_env(s, seed=0)
    M, Z = s.n_eves, s.observation.history
    for agent in env.possible_agents:
        space = env.observation_space(agent)
        assert space is env.observation_space(agent)
        assert space.shape == (raw.observation_space(agent).shape[0] - M * Z * 4 + M * 4,)
        assert env.observation_layouts[agent].names == transform.observation_names(agent)
        assert env.observation_layouts[agent].names[-4:] == ("eve_2.est.x_m", "eve_2.est.y_m", "eve_2.est.z_m",
                                                             "eve_2.seen")
        assert env.action_space(agent) == raw.action_space(agent)
    assert env.state_space.shape == (len(transform.state_names()),)
    assert env.state_layout.names == transform.state_names()


def test_wrapped_observations_are_the_transform_of_the_raw_ones(predictor):
    s = load_scenario("approach")
    raw, env = marjam.parallel_env(s, seed=0), EveEstimateWrapper(marjam.parallel_env(s, seed=0), predictor)
    transform = env.transform
    raw_obs, raw_infos = raw.reset(seed=4)
    obs, infos = env.reset(seed=4)
    rng = np.random.default_rng(0)
    kinds = set()
    while True:
        for agent in env.possible_agents:
            expected = transform.observation(agent, raw_obs[agent])
            assert obs[agent].dtype == np.float32 and np.array_equal(obs[agent], expected), agent
            assert env.observation_space(agent).contains(obs[agent]), agent
        state = env.state()
        assert np.array_equal(state, transform.state(raw.state()[None])[0])
        assert env.state_space.contains(state)
        # the infos: the raw ones, with each Eve's estimate and its kind
        hist = raw_obs["alice"][-s.n_eves * s.observation.history * 4:].reshape(s.n_eves, -1, 4)
        for agent in env.possible_agents:
            info = infos[agent]
            assert {k: v for k, v in info.items() if k != "eve_estimates"} == {
                k: v for k, v in raw_infos[agent].items() if k != "eve_estimates"}
            for m, eve in enumerate(eve_names(s)):
                entry = info["eve_estimates"][eve]
                seen = hist[m, -1, 3] == 1.0
                assert entry["kind"] == ESTIMATE_KINDS[OBSERVED if seen else PREDICTED]
                assert entry["position_m"] == obs[agent][-4 * s.n_eves + 4 * m:][:3].astype(np.float64).tolist()
                if seen:
                    assert entry["position_m"] == hist[m, -1, :3].astype(np.float64).tolist()
                kinds.add(entry["kind"])
        if not env.agents:
            break
        actions = {a: rng.uniform(-1, 1, 4) for a in env.agents}
        raw_obs, _, _, _, raw_infos = raw.step(actions)
        obs, _, _, truncations, infos = env.step(actions)
    assert kinds == {"observed", "predicted"} and all(truncations.values())
    assert env.unwrapped.estimator is transform  # the "human" stream shows the same estimates


class Scripted(Policy):
    """Plays a fixed action sequence [N, U, 4] (one copy)."""

    name = "scripted"

    def __init__(self, actions):
        self.actions, self.slot = actions, 0

    def act(self, obs_alice, obs_bobs, state):
        self.slot += 1
        return self.actions[self.slot - 1][None]


def test_the_wrappers_estimates_are_those_an_evaluation_records(predictor):
    """Episode k of an evaluation seeded s is the episode after reset(seed=s + k): with the same
    actions, the wrapper's infos hold the recorded eve_estimate and eve_estimate_kind, bit for bit."""
    s = load_scenario("approach")
    actions = np.random.default_rng(1).uniform(-1, 1, (s.time.slots, 2, 4))
    transform = EveEstimateTransform(s, predictor)
    recorder = EpisodeRecorder()
    evaluate(s, Scripted(actions), episodes=1, seed=1000, progress=False, recorder=recorder, estimator=transform)
    episode, = recorder.episodes
    env = EveEstimateWrapper(marjam.parallel_env(s), transform)
    _, infos = env.reset(seed=1000)
    for t in range(s.time.slots + 1):
        estimates = infos["bob_0"]["eve_estimates"]
        for m, eve in enumerate(eve_names(s)):
            assert np.array_equal(np.array(estimates[eve]["position_m"]), episode.eve_estimate[t, m]), t
            assert estimates[eve]["kind"] == ESTIMATE_KINDS[int(episode.eve_estimate_kind[t, m])], t
        if t < s.time.slots:
            infos = env.step(dict(zip(env.possible_agents, actions[t])))[4]


def test_an_evaluation_takes_the_estimates_from_the_estimator_not_the_policy(predictor):
    assert not hasattr(Policy, "eve_estimate")  # no hook: any policy, the transform's estimates
    s = load_scenario("approach")
    transform = EveEstimateTransform(s, predictor)

    def kinds(**kwargs):
        recorder = EpisodeRecorder()
        evaluate(s, HoverPolicy(s), episodes=2, seed=1000, progress=False, recorder=recorder, **kwargs)
        return {int(k) for e in recorder.episodes for k in e.eve_estimate_kind.ravel()}

    assert kinds(estimator=transform) == {OBSERVED, PREDICTED}
    assert HELD in kinds() and PREDICTED not in kinds()
    # a learned policy's default estimator is the transform its inputs go through
    assert LearnedPolicy(None, NetworkInputs(s, transform), None).estimator is transform
    assert LearnedPolicy(None, NetworkInputs(s), None).estimator is None


def test_the_wrapper_refuses_a_transform_built_for_another_scenario():
    s, other = load_scenario("approach"), load_scenario("extended")
    with pytest.raises(ValueError, match="does not fit"):
        EveEstimateWrapper(marjam.parallel_env(s), EveEstimateTransform(other, untrained(other)))
    with pytest.raises(ValueError, match="was not built for scenario"):
        EveEstimateWrapper(marjam.parallel_env(s), untrained(other))
