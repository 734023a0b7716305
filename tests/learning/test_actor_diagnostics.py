"""What the periodic evaluations record of the actor's learning (SAC-CVAE and SAC): the entropy's
target, the gradient each term of the actor's loss puts on the actors, zeta's quantiles; recorded
without changing what the run trains."""

import json

import pytest

from marjam.learning.algorithms import algo_config_for
from marjam.learning.learners import OffPolicyLearner
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(steps=96, envs=2, eval_every=48, eval_episodes=1, learning_starts=24, predictor=False,
           updates_per_step=1.0, seed=3)
GRADS = ("actor_grad_q", "actor_grad_regulariser", "actor_grad_entropy")
ZETAS = ("zeta_p10", "zeta_p50", "zeta_p90")


def _train(tmp_path, algo, **algo_config):
    trainer = Trainer(SHORT, TrainConfig(algo=algo, **RUN), out=tmp_path, progress=False,
                      algo_config=algo_config_for(algo, algo_config))
    trainer.train()
    return [json.loads(line)["train"] for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]


def test_each_evaluation_of_sac_cvae_records_the_entropy_target_the_three_gradients_and_zetas_quantiles(tmp_path):
    last = _train(tmp_path, "sac-cvae")[-1]
    assert last["target_entropy"] == -2 * 2 * 4  # -dim(latent): two actors, twice their 4 actions
    assert all(last[key] > 0 for key in GRADS)
    assert -1 <= last["zeta_p10"] <= last["zeta_p50"] <= last["zeta_p90"] <= 1
    assert "entropy" in last and "alpha" in last


def test_sac_records_its_two_terms_and_no_zeta(tmp_path):
    last = _train(tmp_path, "sac")[-1]
    assert last["target_entropy"] == -2 * 4 and last["actor_grad_q"] > 0 and last["actor_grad_entropy"] > 0
    assert "actor_grad_regulariser" not in last and not any(key in last for key in ZETAS)


def test_without_the_q_term_its_gradient_is_zero(tmp_path):
    last = _train(tmp_path, "sac-cvae", q_scale=0.0)[-1]
    assert last["actor_grad_q"] == 0.0 and last["actor_grad_regulariser"] > 0


@pytest.mark.parametrize("algo", ["sac-cvae", "sac"])
def test_recording_them_changes_nothing_the_run_trains(tmp_path, monkeypatch, algo):
    with_them = _train(tmp_path / "with", algo)
    monkeypatch.setattr(OffPolicyLearner, "diagnostics", lambda self: {})
    without = _train(tmp_path / "without", algo)
    recorded = {*GRADS, *ZETAS, "target_entropy"}
    assert [{k: v for k, v in line.items() if k not in recorded} for line in with_them] == without
