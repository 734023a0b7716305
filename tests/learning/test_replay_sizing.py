"""The default replay buffer is sized to the memory (docs/MODEL.md, "Training settings"), an
explicit one is kept or refused, and the large shipped scenarios train past learning_starts."""

import json

import pytest

from marjam.cli import main
from marjam.experiments import load_experiment, run_experiment
from marjam.learning.trainer import TrainConfig, Trainer
from marjam.runs.settings import BUFFER_MEMORY_SHARE, DEFAULT_BUFFER_SIZE

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(algo="sac", steps=48, envs=2, eval_every=48, eval_episodes=1, learning_starts=24, predictor=False)


def test_the_default_replay_buffer_is_sized_to_the_memory_and_says_so(monkeypatch, capsys):
    free = 64 * 2 ** 20
    monkeypatch.setattr("marjam.learning.trainer.available_memory", lambda device: free)
    trainer = Trainer(SHORT, TrainConfig(**RUN), progress=True)
    per = trainer.buffer_bytes(1)
    assert trainer.config.buffer_size == int(BUFFER_MEMORY_SHARE * free // per) < DEFAULT_BUFFER_SIZE
    assert trainer.learner.buffer.capacity == trainer.config.buffer_size
    err = capsys.readouterr().err
    assert f"replay buffer: {trainer.config.buffer_size:,} transitions" in err
    assert f"fewer than the default {DEFAULT_BUFFER_SIZE:,}" in err


def test_the_default_replay_buffer_where_it_fits_is_the_default_size_and_an_explicit_one_is_kept(capsys):
    assert Trainer(SHORT, TrainConfig(**RUN), progress=True).config.buffer_size == DEFAULT_BUFFER_SIZE
    assert "replay buffer" not in capsys.readouterr().err  # nothing to say
    assert Trainer(SHORT, TrainConfig(**RUN, buffer_size=1000), progress=False).config.buffer_size == 1000


def test_an_experiment_run_records_the_replay_capacity_it_ran_with(tmp_path):
    (tmp_path / "tiny.yaml").write_text(
        "name: tiny\nscenarios: [approach]\nalgorithms: [sac, hover]\nbudgets: [48]\nseeds: [0]\n"
        "train: {envs: 2, eval_every: 48, eval_episodes: 1, learning_starts: 24, predictor_episodes: 4}\n")
    out = tmp_path / "results"
    run_experiment(load_experiment(tmp_path / "tiny.yaml"), out, workers=1, progress=False)
    records = {f.parent.name.split("-")[1]: json.loads(f.read_text()) for f in out.glob("*/run.json")}
    config = json.loads(next(out.glob("approach-sac-*/config.json")).read_text())
    assert records["sac"]["replay_buffer_transitions"] == config["train"]["buffer_size"] == DEFAULT_BUFFER_SIZE
    assert "replay_buffer_transitions" not in records["hover"]  # a planner has none


@pytest.mark.slow
@pytest.mark.parametrize("name", ["extended_5x5", "extended_10x10"])
def test_the_large_scenarios_train_past_learning_starts_at_the_default_buffer(name, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", name, "--algo", "sac", "--steps", "256", "--envs", "2", "--learning-starts", "128",
                 "--eval-every", "256", "--eval-episodes", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"replay buffer {DEFAULT_BUFFER_SIZE:,} transitions" in err
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert metrics[-1]["updates"] > 0
