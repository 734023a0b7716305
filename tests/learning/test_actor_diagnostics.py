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
    # -dim of what the actor samples: two actors, each a latent twice its 4 actions and a residual of 4
    assert last["target_entropy"] == -2 * (2 * 4 + 4)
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


def test_the_decoder_only_policy_is_the_decoder_at_z_zero_under_the_optimal_condition(tmp_path):
    import torch

    from marjam.learning.trained import LearnedPolicy, load_trained

    _train(tmp_path, "sac-cvae")
    trained = load_trained(tmp_path)
    agent = trained.agent
    inputs = {k: torch.randn(5, d) for k, d in trained.inputs(trained.scenario).dims.items()}
    x = agent.stack_inputs(inputs)
    c = agent._condition(x, torch.ones(5, 1))
    by_hand = agent.joint_action(agent.cvae.decode(torch.zeros(*c.shape[:2], 2 * 4), c))
    assert torch.equal(agent.act(inputs, True, decoder_only=True), by_hand)
    assert not torch.equal(agent.act(inputs, True), by_hand)  # the actor's mean latent is not 0
    with pytest.raises(ValueError, match="SAC-CVAE"):
        LearnedPolicy(load_trained(_sac_run(tmp_path / "sac")).agent, None, None, decoder_only=True)


def _sac_run(folder):
    _train(folder, "sac")
    return folder


def test_eval_decoder_only_evaluates_the_same_episodes_and_other_runs_refuse_it(tmp_path, capsys):
    import json as json_

    from marjam.cli import main

    _train(tmp_path / "cvae", "sac-cvae")
    assert main(["eval", str(tmp_path / "cvae"), "--decoder-only", "--episodes", "2", "--json"]) == 0
    decoder = json_.loads(capsys.readouterr().out)
    assert decoder["policy"] == "sac-cvae (decoder only)" and [e["seed"] for e in decoder["per_episode"]] == [1000, 1001]
    assert main(["eval", str(_sac_run(tmp_path / "sac")), "--decoder-only"]) == 2
    assert "is a sac run, which has no decoder" in capsys.readouterr().err
    assert main(["eval", "--policy", "hover", "--scenario", "approach", "--decoder-only"]) == 2
