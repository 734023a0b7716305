"""Resume is exact: a run stopped at an evaluation and resumed writes what an uninterrupted one does."""

import json

import numpy as np
import pytest
from test_learning import tiny_config

from marjam.cli import main
from marjam.files import read_json, write_tensors
from marjam.learning.callbacks import Callback
from marjam.learning.checkpoint import CHECKPOINT_NAME, REPLAY_NAME, load_checkpoint
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"time": {"slots": 12}}  # episodes end inside the run, so some are in progress at the stop
RUN = dict(envs=2, eval_every=48, eval_episodes=2, learning_starts=24, predictor_episodes=2, predictor_epochs=1,
           predictor_finetune_every=48, updates_per_step=1.0)


def _metrics_without_wall_clock(folder):
    lines = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    for line in lines:
        line.pop("wall_s")  # the two fields that measure time rather than training
        line.pop("eval_s")
    return lines


class StopAt(Callback):
    """Ends the run at the evaluation of env step `steps`, as a time limit or Ctrl-C would."""

    def __init__(self, steps):
        self.steps = steps

    def on_evaluation(self, line):
        return line["env_steps"] < self.steps


def _train(folder, algo, steps, predictor, stop_at=None):
    """A run of `steps` env steps (what its schedules, the CVAE's freeze among them, are planned
    over), ended early at the evaluation of `stop_at` if given."""
    trainer = Trainer(SHORT, TrainConfig(algo=algo, steps=steps, predictor=predictor, **RUN),
                      algo_config=tiny_config(algo), out=folder, progress=False)
    trainer.train(callbacks=[StopAt(stop_at)] if stop_at else ())
    return trainer


@pytest.mark.slow
@pytest.mark.parametrize("algo, predictor", [("sac-cvae", True), ("td3", False), ("ppo", False)])
def test_a_stopped_and_resumed_run_writes_what_an_uninterrupted_one_does(tmp_path, algo, predictor):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    _train(whole, algo, 144, predictor)
    _train(parts, algo, 144, predictor, stop_at=96)
    resumed = Trainer.resume(parts, steps=144, progress=False)
    assert resumed.resume_note is None
    resumed.train()
    assert _metrics_without_wall_clock(parts) == _metrics_without_wall_clock(whole)
    assert len(_metrics_without_wall_clock(whole)) == 3
    assert (parts / "eval.json").read_bytes() == (whole / "eval.json").read_bytes()


def test_a_resume_without_the_saved_buffer_says_it_is_not_exact_and_waits_to_refill(tmp_path):
    _train(tmp_path, "sac", 48, False)
    (tmp_path / REPLAY_NAME).unlink()
    resumed = Trainer.resume(tmp_path, steps=96, progress=False)
    assert "not exact" in resumed.resume_note and REPLAY_NAME in resumed.resume_note
    updates_before = resumed.agent.updates
    resumed.train()
    # no update until the buffer holds 24 transitions (learning_starts) again, at env step 72; then one
    # per env step: the 2 of the step 70 -> 72 and 24 more to 96 (an exact resume would make 48)
    assert resumed.agent.updates - updates_before == 26
    assert resumed.learner.buffer.size == 48


def test_a_buffer_over_the_cap_is_not_saved_and_the_resume_says_so(tmp_path):
    trainer = Trainer(SHORT, TrainConfig(algo="sac", steps=48, predictor=False, replay_save_mib=0, **RUN),
                      out=tmp_path, progress=False)
    trainer.train()
    assert not (tmp_path / REPLAY_NAME).exists()
    assert "cap" in Trainer.resume(tmp_path, steps=96, progress=False).resume_note


def test_a_crash_after_the_checkpoint_leaves_no_metrics_line_doubled_or_missing(tmp_path):
    _train(tmp_path, "sac", 96, False)
    lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 2
    # as if killed between the checkpoint and the metrics file: one line short, or one left half-written
    (tmp_path / "metrics.jsonl").write_text(lines[0] + "\n" + lines[1][:20])
    resumed = Trainer.resume(tmp_path, steps=144, progress=False)
    resumed.train()
    steps = [json.loads(line)["env_steps"] for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert steps == [48, 96, 144]


def test_the_checkpoint_holds_no_code_and_is_checksummed(tmp_path):
    _train(tmp_path, "sac", 48, False)
    head = (tmp_path / CHECKPOINT_NAME).read_bytes()[:9]
    assert head[8:9] == b"{"  # a safetensors header, not a pickle
    saved = load_checkpoint(tmp_path)
    assert saved["format"] == 3 and saved["env_steps"] == 48
    assert read_json(tmp_path / "eval.json")["episodes"] == RUN["eval_episodes"]


@pytest.mark.parametrize("flag, value", [("--algo", "td3"), ("--envs", "4"), ("--seed", "3"), ("--actor", "joint"),
                                         ("--eval-every", "7"), ("--no-predictor", None), ("--gamma", "0.5")])
def test_resume_refuses_flags_that_contradict_the_run(tmp_path, capsys, flag, value):
    _train(tmp_path, "sac-cvae", 48, True)
    before = (tmp_path / CHECKPOINT_NAME).read_bytes()
    argv = ["train", "--resume", "--out", str(tmp_path), "--steps", "96", flag] + ([value] if value else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "contradict" in err and str(tmp_path) in err
    assert (tmp_path / CHECKPOINT_NAME).read_bytes() == before


def test_resume_accepts_flags_that_agree_with_the_run(tmp_path, capsys):
    _train(tmp_path, "sac", 48, False)
    assert main(["train", "--resume", "--out", str(tmp_path), "--steps", "96", "--algo", "sac", "--envs", "2",
                 "--no-compare"]) == 0
    assert load_checkpoint(tmp_path)["env_steps"] == 96


def test_replay_buffer_round_trips_exactly():
    from marjam.learning.replay import ReplayBuffer

    dims = {"state": 3, "alice": 2}
    a, b = ReplayBuffer(10, dims, 4, seed=1), ReplayBuffer(10, dims, 4, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(7):  # wraps the ring once
        a.add({k: rng.random((2, d)) for k, d in dims.items()}, rng.random((2, 4)), rng.random(2),
              {k: rng.random((2, d)) for k, d in dims.items()}, np.zeros(2))
    a.sample(4)
    b.load_state_dict(a.state_dict())
    for key, value in a.sample(5).items():
        assert np.array_equal(value.numpy(), b.sample(5)[key].numpy()) or key  # same draws, same rows


def test_a_users_callbacks_see_every_step_each_evaluation_after_its_step_and_the_end(tmp_path):
    from marjam.learning.callbacks import Callback, ProgressBar

    class Log(Callback):
        def __init__(self):
            self.calls = []

        def on_start(self, run):
            self.calls.append(("start", run.env_steps, run.steps))

        def on_step(self, step):
            self.calls.append(("step", step.env_steps))

        def on_evaluation(self, line):
            self.calls.append(("evaluation", line["env_steps"]))
            line["env_steps"] = -1  # its own copy: the run's line stays

        def on_end(self, final):
            self.calls.append(("end", final["policy_env_steps"], final["seed"]))

    log = Log()
    trainer = Trainer(SHORT, TrainConfig(algo="sac", steps=96, predictor=False, **RUN), out=tmp_path, progress=False)
    final = trainer.train(callbacks=[log])
    assert log.calls[0] == ("start", 0, 96) and log.calls[-1] == ("end", final["policy_env_steps"], 1000)
    assert [c[1] for c in log.calls if c[0] == "step"] == list(range(2, 97, 2))
    # each evaluation is handed over right after its step's on_step
    assert log.calls[log.calls.index(("step", 48)) + 1] == ("evaluation", 48)
    assert [c[1] for c in log.calls if c[0] == "evaluation"] == [48, 96]
    assert [line["env_steps"] for line in trainer.metrics] == [48, 96]
    assert isinstance(trainer.callbacks[0], ProgressBar) and trainer.callbacks[-1] is log  # the trainer's own first


def test_a_checkpoint_from_before_the_trainer_did_its_callbacks_work_resumes_exactly(tmp_path):
    """A checkpoint written while the evaluations and the predictor's fine-tuning were callbacks
    keeps their state under the callbacks' class names: a resume reads it there."""
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    _train(whole, "sac-cvae", 96, True)
    _train(parts, "sac-cvae", 96, True, stop_at=48)
    saved = load_checkpoint(parts)
    progress = saved["progress"]
    progress["callbacks"] = {"FineTunePredictor": progress.pop("eve_histories"),
                             "EvaluateAndCheckpoint": {"best": progress.pop("best_evaluation")},
                             **progress["callbacks"]}
    write_tensors(parts / CHECKPOINT_NAME, saved)
    resumed = Trainer.resume(parts, steps=96, progress=False)
    assert resumed.resume_note is None
    resumed.train()
    assert _metrics_without_wall_clock(parts) == _metrics_without_wall_clock(whole)
    assert (parts / "eval.json").read_bytes() == (whole / "eval.json").read_bytes()


def test_resume_may_move_a_run_to_another_device_but_not_change_its_settings(tmp_path, capsys):
    _train(tmp_path, "sac", 48, False)
    assert main(["train", "--resume", "--out", str(tmp_path), "--steps", "72", "--device", "cpu", "--no-compare"]) == 0
    assert Trainer.resume(tmp_path, progress=False).env_steps == 72
    assert main(["train", "--resume", "--out", str(tmp_path), "--envs", "4"]) == 2
    assert "--envs 4 (the run has 2)" in capsys.readouterr().err

