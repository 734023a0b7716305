"""A run folder holds one run: `marjam train` never trains a new run over an old one (--resume or
--overwrite, or a fresh default name), a replay buffer is taken only for its own run's checkpoint,
--resume continues only a run of marjam's own learners with its own checkpoint, and a tuning
trial continues only its own study's folder; a bad study database is refused, its password hidden."""

import json
import shutil

import pytest

from marjam.cli import main
from marjam.learning.checkpoint import CHECKPOINT_NAME, REPLAY_NAME
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"time": {"slots": 12}}
RUN = dict(envs=2, eval_every=48, eval_episodes=1, learning_starts=24, predictor=False, updates_per_step=1.0)
FLAGS = ["--envs", "2", "--eval-every", "16", "--eval-episodes", "1", "--learning-starts", "8", "--no-predictor",
         "--no-compare"]


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text("name: tiny\ntime: {slots: 12}\nvessel: {bank_size: 2}\n")
    return path


def _train(args, capsys):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def test_train_refuses_a_folder_holding_a_run_without_resume_and_overwrite_clears_it(tmp_path, tiny, capsys):
    out = tmp_path / "run"
    assert _train(["train", tiny, "--algo", "sac", "--steps", "32", *FLAGS, "--out", out], capsys)[0] == 0
    before = (out / CHECKPOINT_NAME).read_bytes()
    status, err = _train(["train", tiny, "--algo", "sac", "--steps", "16", *FLAGS, "--out", out], capsys)
    assert status == 2 and "holds a run already" in err and "--resume" in err and "--overwrite" in err
    assert (out / CHECKPOINT_NAME).read_bytes() == before  # untouched
    (out / "notes.txt").write_text("the old run's")
    assert _train(["train", tiny, "--algo", "sac", "--steps", "16", *FLAGS, "--out", out, "--overwrite"],
                  capsys)[0] == 0
    assert not (out / "notes.txt").exists()  # cleared first
    assert [json.loads(line)["env_steps"] for line in (out / "metrics.jsonl").read_text().splitlines()] == [16]
    assert _train(["train", "--resume", "--overwrite", "--out", out], capsys)[0] == 2


def test_a_default_run_folder_holding_a_run_gets_a_fresh_name(tmp_path, tiny, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _train(["train", tiny, "--algo", "sac", "--steps", "16", *FLAGS], capsys)[0] == 0
    first = tmp_path / "runs" / "tiny-sac-seed0"
    before = (first / CHECKPOINT_NAME).read_bytes()
    status, err = _train(["train", tiny, "--algo", "sac", "--steps", "16", *FLAGS], capsys)
    assert status == 0
    assert "run folder runs/tiny-sac-seed0-2 (runs/tiny-sac-seed0 holds an earlier run)" in err.splitlines()[0]
    assert (first / CHECKPOINT_NAME).read_bytes() == before
    assert (tmp_path / "runs" / "tiny-sac-seed0-2" / "eval.json").is_file()


def test_a_replay_buffer_of_another_run_at_the_same_env_step_is_not_taken(tmp_path):
    for name, seed in (("a", 0), ("b", 1)):
        Trainer(SHORT, TrainConfig(algo="sac", steps=48, seed=seed, **RUN), out=tmp_path / name,
                progress=False).train()
    assert Trainer.resume(tmp_path / "a", steps=96, progress=False).resume_note is None
    shutil.copy(tmp_path / "b" / REPLAY_NAME, tmp_path / "a" / REPLAY_NAME)  # same env step, another run
    note = Trainer.resume(tmp_path / "a", steps=96, progress=False).resume_note
    assert "not exact" in note and "belongs to another run" in note


def test_resume_refuses_another_algorithms_checkpoint_and_a_torchrl_run(tmp_path, tiny, capsys):
    runs = {}
    for algo in ("sac", "ppo"):
        runs[algo] = tmp_path / algo
        assert _train(["train", tiny, "--algo", algo, "--steps", "16", *FLAGS, "--out", runs[algo]], capsys)[0] == 0
    status, err = _train(["train", "--resume", "--out", runs["sac"], "--algo", "ppo", "--steps", "32"], capsys)
    assert status == 2 and "--algo 'ppo' (the run has 'sac')" in err
    shutil.copy(runs["ppo"] / CHECKPOINT_NAME, runs["sac"] / CHECKPOINT_NAME)  # another algorithm's, copied in
    status, err = _train(["train", "--resume", "--out", runs["sac"], "--steps", "32"], capsys)
    assert status == 2 and "a checkpoint of ppo" in err and "records a run of sac" in err

    torchrl = tmp_path / "torchrl"  # what a TorchRL learner's run folder holds
    torchrl.mkdir()
    shutil.copy(runs["ppo"] / "config.json", torchrl / "config.json")
    (torchrl / "torchrl_policy.pt").write_bytes(b"weights")
    status, err = _train(["train", "--resume", "--out", torchrl, "--steps", "32"], capsys)
    assert status == 2 and "TorchRL learner's run" in err


# --- tuning ---------------------------------------------------------------------------------------

TUNE = ["approach", "--budget", "200", "--eval-every", "100", "--trials", "1"]


def test_two_studies_on_one_tuning_folder_never_share_a_trial_folder(tmp_path, capsys):
    optuna = pytest.importorskip("optuna")
    out = tmp_path / "tune"
    assert main(["tune", *TUNE, "--algo", "sac", "--out", str(out)]) == 0
    sac = out / "trial-0000-approach-sac"
    before = (sac / "eval.json").read_bytes()
    assert main(["tune", *TUNE, "--algo", "td3", "--out", str(out)]) == 0
    td3 = optuna.load_study(study_name="approach-td3", storage=f"sqlite:///{out / 'study.db'}").trials[0]
    assert td3.user_attrs["folder"] == "trial-0000-approach-td3"
    assert json.loads((out / td3.user_attrs["folder"] / "config.json").read_text())["train"]["algo"] == "td3"
    assert (sac / "eval.json").read_bytes() == before  # the sac study's trial, neither resumed nor scored

    # a folder at a trial's name that its study did not write is refused, never continued or cleared
    stranger = out / "trial-0000-approach-ddpg"
    stranger.mkdir()
    shutil.copy(sac / CHECKPOINT_NAME, stranger / CHECKPOINT_NAME)
    capsys.readouterr()
    assert main(["tune", *TUNE, "--algo", "ddpg", "--out", str(out)]) == 2
    assert "holds another's files" in capsys.readouterr().err
    assert (stranger / CHECKPOINT_NAME).is_file()


@pytest.mark.parametrize("storage, says", [
    ("not a url", "not a database URL"),
    ("postgresql://user:s3cret@localhost:1/marjam", "--storage postgresql://user:***@localhost:1/marjam"),
    ("corrupt", "corrupt or not a study database"),
])
def test_a_bad_study_database_is_refused_in_one_paragraph_without_its_password(tmp_path, capsys, storage, says):
    pytest.importorskip("optuna")
    if storage == "corrupt":
        (tmp_path / "study.db").write_text("not sqlite")
        storage = f"sqlite:///{tmp_path / 'study.db'}"
    assert main(["tune", *TUNE, "--algo", "sac", "--out", str(tmp_path), "--storage", storage]) == 2
    err = capsys.readouterr().err
    assert says in err and "s3cret" not in err and "Traceback" not in err
