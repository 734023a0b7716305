"""benchmarks/decoder_reach.py: how often a reference policy acts outside what a SAC-CVAE run's
decoder reaches, checked on a decoder whose reach is known exactly."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from marjam.learning.algorithms import algo_config_for
from marjam.learning.trained import load_trained
from marjam.learning.trainer import TrainConfig, Trainer
from marjam.policies import Policy
from marjam.sim.simulator import BatchedSimulator

ROOT = Path(__file__).parents[2]
spec = importlib.util.spec_from_file_location("decoder_reach", ROOT / "benchmarks" / "decoder_reach.py")
decoder_reach = importlib.util.module_from_spec(spec)
spec.loader.exec_module(decoder_reach)

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(steps=48, envs=2, eval_every=48, eval_episodes=1, learning_starts=24, predictor=False, seed=3)
HALF_REACH = 0.5 * np.tanh(2.0)  # decode = 0.5 tanh(z) on the first latents, z in [-2, 2]


def _train(folder, algo):
    Trainer(SHORT, TrainConfig(algo=algo, **RUN), out=folder, progress=False, algo_config=algo_config_for(algo, {})).train()
    return folder


@pytest.fixture(scope="module")
def cvae_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("cvae"), "sac-cvae")


@pytest.fixture
def half_view(cvae_run):
    """The run's decoder replaced by 0.5 tanh of each action's first latent: it reaches +-0.48 exactly."""
    view = decoder_reach.DecoderView(load_trained(cvae_run))
    width = view.agent.member_action_dim
    view.agent.cvae.decode = lambda latent, condition: 0.5 * torch.tanh(latent[..., :width])
    return view


class Constant(Policy):
    name = "constant"

    def __init__(self, value):
        self.value = value

    def act(self, obs_alice, obs_bobs, state):
        return np.full((len(obs_alice), 2, 4), self.value)


def test_actions_beyond_the_decoders_reach_count_in_every_slot_by_their_distance_and_those_within_not(half_view):
    beyond = decoder_reach.reach(half_view, Constant(0.9), episodes=2, seed=2000)
    np.testing.assert_allclose(beyond["outside"], 1.0)
    np.testing.assert_allclose(beyond["distance"], 0.9 - HALF_REACH, atol=0.02)
    np.testing.assert_allclose(beyond["span"], 2 * HALF_REACH, atol=0.02)
    np.testing.assert_allclose(beyond["low"], -HALF_REACH, atol=0.02)
    np.testing.assert_allclose(beyond["high"], HALF_REACH, atol=0.02)
    within = decoder_reach.reach(half_view, Constant(-0.3), episodes=2, seed=2000)
    np.testing.assert_allclose(within["outside"], 0.0)
    np.testing.assert_allclose(within["distance"], 0.0, atol=0.02)


def test_the_projected_reference_plays_the_nearest_action_the_decoder_reaches(half_view):
    projected = decoder_reach.Projected(Constant(0.9), half_view)
    obs_alice, obs_bobs, state = (np.asarray(v) for v in _first_observations(half_view))
    np.testing.assert_allclose(projected.act(obs_alice, obs_bobs, state), HALF_REACH, atol=0.02)
    inside = decoder_reach.Projected(Constant(0.2), half_view).act(obs_alice, obs_bobs, state)
    np.testing.assert_allclose(inside, 0.2, atol=0.02)


def _first_observations(view):
    return BatchedSimulator(view.scenario, num_envs=2, seed=2000, autoreset=False).reset()


def test_the_script_prints_a_row_per_uav_entry_and_refuses_a_run_without_a_decoder(cvae_run, tmp_path, capsys):
    decoder_reach.main([str(cvae_run), "--reference", "hover", "--episodes", "1", "--projected"])
    out = capsys.readouterr().out
    assert "| alice, dx |" in out and "| bob_0, p |" in out and "| hover, projected onto the decoder |" in out
    with pytest.raises(SystemExit) as exit_:
        decoder_reach.main([str(_train(tmp_path / "sac", "sac")), "--reference", "hover"])
    assert exit_.value.code == 2 and "this run is sac" in capsys.readouterr().err
