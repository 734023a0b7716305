"""The policy a run ends with: its best evaluation on the validation seeds (best.pt), or its last;
and presets, which sit under a run's own settings."""

import json

import pytest
import torch

from marjam.cli import main
from marjam.errors import InvalidInput
from marjam.evaluation import evaluate
from marjam.experiments import experiment_from_dict
from marjam.learning.callbacks import Callback
from marjam.learning.checkpoint import BEST_NAME, CHECKPOINT_NAME, load_checkpoint
from marjam.runs.settings import PRESETS, preset
from marjam.learning.trained import LearnedPolicy, load_trained
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(algo="sac", steps=192, envs=2, eval_every=24, eval_episodes=2, learning_starts=24, predictor=False,
           updates_per_step=1.0)


def _lines(folder):
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


def _same_networks(a, b):
    return all(torch.equal(a[k], b[k]) for k in a)


def sabotage(trainer, after):
    """Wreck `trainer`'s networks before its first update past env step `after` (its evaluation
    there done): the later evaluations fall below the earlier ones (this run's, unsabotaged, rise at
    every evaluation).  The learner is wrapped, since callbacks only observe."""
    learn = trainer.learner.learn

    def wreck_then_learn(env_steps):
        if env_steps == after + trainer.config.envs:
            with torch.no_grad():
                for parameter in trainer.agent.parameters():
                    parameter.mul_(-3.0)
        return learn(env_steps)

    trainer.learner.learn = wreck_then_learn


@pytest.fixture(scope="module")
def best_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("best")
    trainer = Trainer(SHORT, TrainConfig(**RUN), out=folder, progress=False)
    sabotage(trainer, after=96)
    return folder, trainer, trainer.train()


def test_a_run_ends_with_its_best_validation_evaluation(best_run):
    folder, trainer, final = best_run
    lines = _lines(folder)
    rewards = [line["eval"]["total_reward"]["mean"] for line in lines]
    best_step = lines[rewards.index(max(rewards))]["env_steps"]  # the first of equal bests
    assert final["policy_env_steps"] == best_step == 96
    assert json.loads((folder / "eval.json").read_text())["policy_env_steps"] == best_step
    best, latest = load_checkpoint(folder / BEST_NAME), load_checkpoint(folder / CHECKPOINT_NAME)
    assert best["env_steps"] == best_step and latest["env_steps"] == RUN["steps"]
    assert "progress" not in best and latest["progress"] is not None
    # the trainer's model is now the best one, and so is what a run folder loads
    assert _same_networks(trainer.agent.state_dict(), best["agent"]["networks"])
    assert _same_networks(load_trained(folder).agent.state_dict(), best["agent"]["networks"])


def test_the_final_evaluation_is_that_of_the_best_model_on_the_test_seeds(best_run):
    folder, _, final = best_run
    model = load_trained(folder)
    again = evaluate(model.scenario, LearnedPolicy(model.agent, model.inputs(), model.normalisers), 2, 1000,
                     progress=False)
    assert again["metrics"] == final["metrics"] and final["seed"] == 1000


def test_each_line_counts_its_evaluation_seconds_inside_the_wall_clock(best_run):
    lines = _lines(best_run[0])
    assert all(0 <= line["eval_s"] <= line["wall_s"] for line in lines) and lines[-1]["eval_s"] > 0  # 2 decimals
    assert [line["eval_s"] for line in lines] == sorted(line["eval_s"] for line in lines)


def test_final_policy_last_keeps_no_best_file_and_ends_where_training_stopped(tmp_path):
    trainer = Trainer(SHORT, TrainConfig(**{**RUN, "steps": 96}, final_policy="last"), out=tmp_path, progress=False)
    final = trainer.train()
    assert final["policy_env_steps"] == 96 and not (tmp_path / BEST_NAME).exists()
    assert _same_networks(load_trained(tmp_path).agent.state_dict(),
                          load_checkpoint(tmp_path / CHECKPOINT_NAME)["agent"]["networks"])


def test_the_paper_preset_is_the_papers_settings_under_a_runs_own(tmp_path):
    paper = preset("paper")
    assert paper.train["updates_per_step"] == 1.0 and paper.train["final_policy"] == "last"
    assert all(paper.algorithm[a]["batch_size"] == 128 for a in ("sac-cvae", "sac", "ddpg", "td3"))
    with pytest.raises(InvalidInput, match="unknown; the presets are paper"):
        preset("fast")
    experiment = experiment_from_dict({"name": "x", "preset": "paper", "scenarios": ["approach"], "algorithms": ["sac"], "budgets": [100],
                                       "train": {"envs": 4}, "algo_config": {"sac": {"lr": 1e-3}}})
    assert experiment.train == {**PRESETS["paper"].train, "envs": 4}  # the file's own value wins
    assert experiment.algo_config["sac"] == {"batch_size": 128, "lr": 1e-3}
    assert experiment.plans[0].algo_config.batch_size == 128


def test_train_with_the_paper_preset_records_its_settings(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "approach", "--preset", "paper", "--algo", "sac", "--steps", "16", "--envs", "2",
                 "--eval-every", "16", "--out", str(out), "--no-compare"]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["train"]["final_policy"] == "last" and config["train"]["updates_per_step"] == 1.0
    assert config["train"]["envs"] == 2 and config["algorithm"]["batch_size"] == 128
    assert main(["train", "--resume", "--out", str(out), "--preset", "paper"]) == 2
    assert "drop --preset" in capsys.readouterr().err


class StopAt(Callback):
    """Ends the run at env step `step`, from `on_step` (or, with `evaluation`, from `on_evaluation`)."""

    def __init__(self, step, evaluation=False):
        self.step, self.evaluation = step, evaluation
        self.ended_with = None

    def on_step(self, step):
        return self.evaluation or step.env_steps < self.step

    def on_evaluation(self, line):
        return not self.evaluation or line["env_steps"] < self.step

    def on_end(self, final):
        self.ended_with = final


def test_a_callback_can_end_a_run_early_with_its_closing_evaluations(tmp_path):
    trainer = Trainer(SHORT, TrainConfig(**RUN), out=tmp_path, progress=False)
    stop = StopAt(50)
    final = trainer.train(callbacks=[stop])
    lines = _lines(tmp_path)
    assert trainer.env_steps == 50 and [line["env_steps"] for line in lines] == [24, 48, 50]
    assert load_checkpoint(tmp_path / CHECKPOINT_NAME)["env_steps"] == 50  # checkpointed where it stopped
    assert final["seed"] == 1000 and (tmp_path / "eval.json").is_file()
    assert stop.ended_with == final


def test_a_callback_can_end_a_run_at_an_evaluation(tmp_path):
    trainer = Trainer(SHORT, TrainConfig(**RUN), out=tmp_path, progress=False)
    final = trainer.train(callbacks=[StopAt(48, evaluation=True)])
    assert [line["env_steps"] for line in _lines(tmp_path)] == [24, 48]  # no closing evaluation needed
    assert trainer.env_steps == 48 and final["policy_env_steps"] in (24, 48)


def test_train_paces_a_binding_budget_as_the_paper_unless_told_otherwise(tmp_path):
    flags = ["--algo", "sac", "--steps", "16", "--eval-every", "16", "--no-compare"]
    paces = {}
    for name, extra in (("budget", []), ("approach", []), ("budget-mine", ["--envs", "2"])):
        scenario = name.split("-")[0]
        assert main(["train", scenario, *flags, *extra, "--out", str(tmp_path / name)]) == 0
        train = json.loads((tmp_path / name / "config.json").read_text())["train"]
        paces[name] = (train["envs"], train["updates_per_step"])
    assert paces == {"budget": (8, 1.0), "approach": (32, 0.125), "budget-mine": (2, 1.0)}

def test_a_time_limit_ends_training_once_the_wall_clock_reaches_it_with_the_closing_evaluations(tmp_path):
    trainer = Trainer(SHORT, TrainConfig(**RUN, time_limit_min=1.0), out=tmp_path, progress=False)
    trainer.clock = lambda: 60.0 if trainer.env_steps >= 50 else 0.0  # a minute passes at env step 50
    final = trainer.train()
    assert trainer.env_steps == 50 and [line["env_steps"] for line in _lines(tmp_path)] == [24, 48, 50]
    assert load_checkpoint(tmp_path / CHECKPOINT_NAME)["env_steps"] == 50
    assert final["seed"] == 1000 and final["policy_env_steps"] in (24, 48, 50)


def test_the_time_limit_is_a_setting_like_any_other(tmp_path, capsys):
    experiment = experiment_from_dict({"name": "x", "train": {"time_limit_min": 15}})
    assert experiment.train == {"time_limit_min": 15.0}
    assert main(["train", "approach", "--time-limit-min", "0", "--out", str(tmp_path / "run")]) == 2
    assert "--time-limit-min: must be more than 0" in capsys.readouterr().err
