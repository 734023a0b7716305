"""A stopped experiment continues each half-trained run from its checkpoint where that resume is
exact, and trains it again where it is not (its replay buffer lost, or the checkpoint another
configuration's): either way the finished run is what an uninterrupted experiment writes."""

import json

import pytest

from marjam.experiments import RUN_MARKER, load_experiment, run_experiment
from marjam.experiments.runner import _train_fields
from marjam.learning.algorithms import algo_config_for
from marjam.learning.callbacks import Callback
from marjam.learning.checkpoint import REPLAY_NAME
from marjam.learning.trainer import Trainer
from marjam.runs.settings import TrainConfig

EXPERIMENT = ("name: stopped\nscenarios: [{scenario}]\nalgorithms: [sac-cvae]\nbudgets: [96]\npredictor: [false]\n"
              "seeds: [0]\ntrain: {{envs: 2, eval_every: 48, eval_episodes: 2, learning_starts: 24, "
              "updates_per_step: 1.0, test_seed: 3000}}\n")


class StopAt(Callback):
    """Ends the run at the evaluation of env step `steps`, as a time limit or a kill would."""

    def __init__(self, steps):
        self.steps = steps

    def on_evaluation(self, line):
        return line["env_steps"] < self.steps


def _experiment(tmp_path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text("name: tiny\ntime: {slots: 12}\nvessel: {bank_size: 2}\n")
    (tmp_path / "exp.yaml").write_text(EXPERIMENT.format(scenario=scenario))
    return load_experiment(tmp_path / "exp.yaml")


def _curve(folder):
    """metrics.jsonl without the two fields that measure time rather than training."""
    lines = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in line.items() if k not in ("wall_s", "eval_s")} for line in lines]


def _stopped(experiment, out, stop_at, **algo_config):
    """The experiment's one run trained into its folder and stopped at `stop_at`, as a kill leaves
    it (a checkpoint, no run.json), with `algo_config` over the plan's."""
    (plan,) = experiment.plans
    trainer = Trainer(plan.scenario, TrainConfig(**_train_fields(plan, experiment.train)), out=out / plan.folder,
                      algo_config=algo_config_for(plan.run.algo, algo_config, scenario=plan.scenario), progress=False)
    trainer.train(callbacks=[StopAt(stop_at)])
    assert not (out / plan.folder / RUN_MARKER).exists()
    return out / plan.folder


@pytest.mark.slow
def test_a_stopped_run_continues_from_its_checkpoint_and_ends_as_an_uninterrupted_one(tmp_path):
    experiment = _experiment(tmp_path)
    run_experiment(experiment, tmp_path / "whole", workers=1, progress=False)
    folder = _stopped(experiment, tmp_path / "parts", 48)
    run_experiment(experiment, tmp_path / "parts", workers=1, progress=False)
    whole = tmp_path / "whole" / folder.name
    assert _curve(folder) == _curve(whole) and len(_curve(whole)) == 2
    assert (folder / "eval.json").read_bytes() == (whole / "eval.json").read_bytes()
    record = json.loads((folder / RUN_MARKER).read_text())
    assert record["resumed_at"] == 48 and "resumed_at" not in json.loads((whole / RUN_MARKER).read_text())
    assert record["train_s"] > 0 and record["identity"] == experiment.plans[0].identity


@pytest.mark.slow
@pytest.mark.parametrize("spoil", ["buffer lost", "another configuration"])
def test_a_stopped_run_is_trained_again_where_its_resume_would_not_be_exact(tmp_path, spoil):
    experiment = _experiment(tmp_path)
    run_experiment(experiment, tmp_path / "whole", workers=1, progress=False)
    folder = _stopped(experiment, tmp_path / "parts", 48, **({"lr": 1e-3} if spoil == "another configuration" else {}))
    if spoil == "buffer lost":
        (folder / REPLAY_NAME).unlink()
    run_experiment(experiment, tmp_path / "parts", workers=1, progress=False)
    whole = tmp_path / "whole" / folder.name
    assert _curve(folder) == _curve(whole)
    assert (folder / "eval.json").read_bytes() == (whole / "eval.json").read_bytes()
    assert "resumed_at" not in json.loads((folder / RUN_MARKER).read_text())
