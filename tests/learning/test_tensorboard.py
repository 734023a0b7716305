"""Every training run writes its curves to a TensorBoard log in its run folder, against env steps;
metrics.jsonl stays the record, and the log's evaluations are its numbers."""

import json
import sys

import numpy as np
import pytest
from test_learning import tiny_config

from marjam.learning.callbacks import Callback, TensorBoardLog, TensorBoardMissing
from marjam.learning.trainer import TrainConfig, Trainer
from marjam.runs.folder import TENSORBOARD_FOLDER

SHORT = {"time": {"slots": 12}}  # episodes of 12 slots: with 2 copies, two end every 24 env steps
RUN = dict(algo="sac-cvae", predictor=False, envs=2, eval_every=48, eval_episodes=2, learning_starts=24,
           updates_per_step=1.0)


def _trainer(folder, steps, **trainer):
    return Trainer(SHORT, TrainConfig(steps=steps, **RUN), algo_config=tiny_config("sac-cvae"), out=folder,
                   progress=False, **trainer)


def _train(folder, steps, **trainer):
    trainer = _trainer(folder, steps, **trainer)
    trainer.train()
    return trainer


def _log(folder, purge=True):
    """{tag: [(env step, value), ...]} as TensorBoard reads the run folder's log."""
    reading = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    log = reading.EventAccumulator(str(folder / TENSORBOARD_FOLDER), size_guidance={"scalars": 0},
                           purge_orphaned_data=purge)
    log.Reload()
    return {tag: [(e.step, e.value) for e in log.Scalars(tag)] for tag in log.Tags()["scalars"]}


def _lines(folder):
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    _train(folder, 96)
    return folder


def test_a_run_logs_episodes_losses_temperature_cvae_terms_evaluations_and_speed(run):
    tags = set(_log(run))
    assert {"train_episode/total_reward", "train_episode/total_secrecy_rate_bit_s_Hz",
            "train_episode/total_energy_j"} <= tags
    assert {"train/q_loss", "train/value_loss", "train/actor_loss", "train/alpha", "train/entropy_nats",
            "train/cvae_loss", "train/reconstruction", "train/cvae_kl_nats"} <= tags
    assert {"eval/total_reward/mean", "eval/total_secrecy_rate_bit_s_Hz/mean", "eval/total_energy_j/mean",
            "eval/rate_violations_slots/max", "time/env_steps_per_s"} <= tags


def test_the_logged_evaluations_and_statistics_are_metrics_jsonls_at_the_same_env_steps(run):
    log, lines = _log(run), _lines(run)
    assert [line["env_steps"] for line in lines] == [48, 96]
    for line in lines:
        at = line["env_steps"]
        for tag, value in [("eval/total_reward/mean", line["eval"]["total_reward"]["mean"]),
                           ("eval/total_secrecy_rate_bit_s_Hz/std", line["eval"]["total_secrecy_rate"]["std"]),
                           ("eval/total_energy_j/min", line["eval"]["total_energy_j"]["min"]),
                           ("train/q_loss", line["train"]["q_loss"])] + \
                ([("train/cvae_kl_nats", line["train"]["cvae_kl"])] if "cvae_kl" in line["train"] else []):
            assert dict(log[tag])[at] == np.float32(value), tag  # TensorBoard keeps float32
    assert "cvae_kl" in lines[0]["train"]  # (with cvae_fraction the CVAE is frozen before a run's end)
    # the two copies' episodes end at env steps 24 and 48: their mean is the line's mean of the last 20
    episodes = dict(log["train_episode/total_reward"])
    assert sorted(episodes) == [24, 48, 72, 96]
    assert np.mean([episodes[24], episodes[48]]) == pytest.approx(lines[0]["train"]["episode_reward"], rel=1e-6)
    assert all(energy > 0 for _, energy in log["train_episode/total_energy_j"])


def test_the_evaluations_diagnostics_join_the_statistics_at_their_env_step(run):
    log, lines = _log(run), _lines(run)
    for key in ("target_entropy_nats", "actor_grad_q", "actor_grad_regulariser", "actor_grad_entropy", "zeta_p50"):
        name = key.removesuffix("_nats")
        assert dict(log[f"train/{key}"])[lines[-1]["env_steps"]] == np.float32(lines[-1]["train"][name]), key


class Killed(Exception):
    pass


class KillAt(Callback):
    """Kills `trainer`'s run at env step `at`, its log's points so far on disk (the worst case:
    the points after the last checkpoint are there for the resumed run to duplicate)."""

    def __init__(self, trainer, at):
        self.trainer, self.at = trainer, at

    def on_step(self, step):
        if step.env_steps == self.at:
            next(c for c in self.trainer.callbacks if isinstance(c, TensorBoardLog)).writer.flush()
            raise Killed


def test_a_killed_and_resumed_run_continues_its_log_with_no_step_twice_or_out_of_order(tmp_path):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    _train(whole, 144)
    killed = _trainer(parts, 144)
    with pytest.raises(Killed):
        killed.train(callbacks=[KillAt(killed, 70)])  # 22 env steps past the checkpoint of step 48
    Trainer.resume(parts, progress=False).train()
    stopped_and_resumed, uninterrupted = _log(parts), _log(whole)
    assert set(stopped_and_resumed) == set(uninterrupted)
    for tag, points in stopped_and_resumed.items():
        steps = [step for step, _ in points]
        assert steps == sorted(set(steps)), tag  # each step once, in order
        assert steps == [step for step, _ in uninterrupted[tag]], tag
        if not tag.startswith("time/"):  # the resume is exact: the same numbers but the speed
            assert points == uninterrupted[tag], tag
    # the stopped run's points after its checkpoint are in the files: TensorBoard drops them (purge_step)
    raw = [step for step, _ in _log(parts, purge=False)["train/q_loss"]]
    assert sorted({step for step in raw if raw.count(step) > 1}) == [52, 56, 60, 64, 68]  # between 48 and 70
    # `tensorboard --logdir` above the run folders names each run by its folder
    reading = pytest.importorskip("tensorboard.backend.event_processing.event_multiplexer")
    runs = reading.EventMultiplexer().AddRunsFromDirectory(str(tmp_path)).Runs()
    assert set(runs) == {f"whole/{TENSORBOARD_FOLDER}", f"parts/{TENSORBOARD_FOLDER}"}


def test_without_tensorboard_a_run_trains_writes_no_log_and_warns_once(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # the import fails
    monkeypatch.setitem(sys.modules, "tensorboard", None)
    with pytest.warns(TensorBoardMissing) as caught:
        _train(tmp_path, 96)
    assert len([w for w in caught if issubclass(w.category, TensorBoardMissing)]) == 1
    assert "pip install tensorboard" in str(caught[0].message)
    assert not (tmp_path / TENSORBOARD_FOLDER).exists()
    assert [line["env_steps"] for line in _lines(tmp_path)] == [48, 96]


def test_a_trainer_told_not_to_writes_no_log(tmp_path):
    _train(tmp_path, 48, tensorboard=False)
    assert not (tmp_path / TENSORBOARD_FOLDER).exists() and (tmp_path / "metrics.jsonl").is_file()


def test_a_run_trained_without_the_log_and_resumed_with_it_gets_its_evaluations_filled_in(tmp_path):
    _train(tmp_path, 48, tensorboard=False)
    Trainer.resume(tmp_path, steps=96, progress=False).train()
    log, lines = _log(tmp_path), _lines(tmp_path)
    assert dict(log["eval/total_reward/mean"]) == {line["env_steps"]: np.float32(line["eval"]["total_reward"]["mean"])
                                                   for line in lines}
    assert dict(log["train/q_loss"])[48] == np.float32(lines[0]["train"]["q_loss"])
    # the training episodes before the resume went unseen: the first logged ends after it
    assert [step for step, _ in log["train_episode/total_reward"]] == [72, 96]
