"""Red team: checkpoints, replay buffers, output paths and inputs a hostile or unlucky user gives.

Each case asserts the exit status (2: refused), that the message names the file or flag, and that
nothing was run or written: no code from a file, no overwritten checkpoint, no half-made output.
"""

import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

import marjam
from marjam.cli import main
from marjam.errors import BadFile, InvalidInput
from marjam.files import UncheckedFile, path_safe, read_tensors, write_tensors
from marjam.learning.checkpoint import (
    CHECKPOINT_NAME,
    REPLAY_NAME,
    load_checkpoint,
    load_training_checkpoint,
)
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(algo="sac", steps=48, envs=2, eval_every=48, eval_episodes=1, learning_starts=24, predictor=False,
           final_policy="last")  # no best.pt: `marjam eval RUN` reads the checkpoint.pt these tests damage


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    Trainer(SHORT, TrainConfig(**RUN), out=folder, progress=False).train()
    return folder


@pytest.fixture
def run(trained, tmp_path):
    """A fresh copy of the trained run folder, to spoil."""
    return Path(shutil.copytree(trained, tmp_path / "run"))


def refused(argv, capsys, *named):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Error:" not in err.split("marjam:")[-1][:30]
    for name in named:
        assert str(name) in err, (name, err)
    return err


def flip(path, offset):
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


# --- checkpoints -------------------------------------------------------------


class _Payload:
    """Pickled, it runs `touch` of a marker file when unpickled."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_a_pickled_payload_in_a_checkpoint_is_never_run(run, capsys, tmp_path):
    marker = tmp_path / "ran"
    torch.save({"format": 2, "agent": _Payload(marker)}, run / CHECKPOINT_NAME)
    err = refused(["eval", run], capsys, run / CHECKPOINT_NAME)
    assert "refused" in err
    assert not marker.exists()


def test_a_checkpoint_with_flipped_tensor_bytes_is_refused(run, capsys):
    path = run / CHECKPOINT_NAME
    flip(path, path.stat().st_size - 100)  # inside the tensor data, after the header
    refused(["eval", run], capsys, path, "checksum mismatch")


def test_resume_refuses_a_corrupt_checkpoint_and_leaves_it_as_it_was(run, capsys):
    path = run / CHECKPOINT_NAME
    flip(path, path.stat().st_size - 100)
    before = path.read_bytes()
    refused(["train", "--resume", "--out", run, "--steps", "96"], capsys, path, "checksum mismatch")
    assert path.read_bytes() == before


@pytest.mark.parametrize("spoil", ["empty", "truncated", "garbage", "header", "text"])
def test_a_cut_or_foreign_checkpoint_is_refused_naming_it(run, capsys, spoil):
    path = run / CHECKPOINT_NAME
    data = path.read_bytes()
    path.write_bytes({"empty": b"", "truncated": data[: len(data) // 2], "garbage": os.urandom(4096),
                      "header": data[:8] + b"{not json" + data[17:], "text": b"hello, I am not a checkpoint\n"}[spoil])
    refused(["eval", run], capsys, path)


def test_a_run_folder_without_a_checkpoint_is_refused(run, capsys):
    (run / CHECKPOINT_NAME).unlink()
    refused(["eval", run], capsys, run / CHECKPOINT_NAME, "no checkpoint")


def test_a_checkpoint_of_another_format_is_refused(run, capsys):
    saved = load_checkpoint(run)
    write_tensors(run / CHECKPOINT_NAME, {**saved, "format": 99})
    refused(["eval", run], capsys, "format 99")


def test_a_checkpoint_missing_its_agent_is_refused(run, capsys):
    saved = load_checkpoint(run)
    del saved["agent"]
    write_tensors(run / CHECKPOINT_NAME, saved)
    refused(["eval", run], capsys, run / CHECKPOINT_NAME, "agent")


def test_a_format_2_checkpoint_is_still_read_with_a_warning(run):
    saved = load_checkpoint(run)
    torch.save({**saved, "format": 2}, run / CHECKPOINT_NAME)
    with pytest.warns(UncheckedFile, match="format-2"):
        again = load_training_checkpoint(run)
    assert again["env_steps"] == saved["env_steps"]


def test_a_corrupt_saved_replay_buffer_is_refused_on_resume(run, capsys):
    path = run / REPLAY_NAME
    flip(path, path.stat().st_size - 8)
    refused(["train", "--resume", "--out", run, "--steps", "96"], capsys, path, "checksum mismatch")


def test_a_tensor_file_refuses_what_it_cannot_hold(tmp_path):
    with pytest.raises(TypeError, match="plain data"):
        write_tensors(tmp_path / "x", {"object": object()})
    assert not (tmp_path / "x").exists()


def test_tensor_files_round_trip_nested_data_and_views(tmp_path):
    base = torch.arange(10.0)
    tree = {"a": base, "view": base[:4], "ints": {3: [1, 2.5, None, True]}, "arr": np.ones((2, 2))}
    write_tensors(tmp_path / "t", tree)
    back = read_tensors(tmp_path / "t")
    assert torch.equal(back["a"], base) and torch.equal(back["view"], base[:4])
    assert back["ints"] == {3: [1, 2.5, None, True]} and back["arr"].shape == (2, 2)


# --- training inputs -----------------------------------------------------------


@pytest.mark.parametrize("changes, key", [({"seed": 1.5}, "seed"), ({"envs": 0}, "envs"), ({"steps": "10"}, "steps"),
                                          ({"algo": "dqn"}, "algo"), ({"eval_every": True}, "eval_every"),
                                          ({"updates_per_step": float("nan")}, "updates_per_step"),
                                          ({"actor": "both"}, "actor")])
def test_a_training_config_with_a_bad_value_is_refused_naming_it(changes, key):
    with pytest.raises(InvalidInput, match=key):
        Trainer(SHORT, TrainConfig(**{**RUN, **changes}), progress=False)


def test_train_refuses_a_buffer_the_memory_cannot_hold_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("marjam.learning.trainer.available_memory", lambda device: 2 ** 30)
    out = tmp_path / "run"
    err = refused(["train", "approach", "--buffer-size", "10000000", "--out", out], capsys, "--buffer-size", "GiB")
    assert "fit" in err and not out.exists()


def test_train_refuses_an_out_path_that_is_a_file_before_any_work(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("mine")
    refused(["train", "approach", "--out", out, "--steps", "16"], capsys, out, "file, not a folder")
    assert out.read_text() == "mine"


def test_a_scenario_name_that_is_a_path_keeps_the_default_run_folder_under_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "evil.yaml").write_text("name: ../../escaped\ntime: {slots: 12}\n")
    assert main(["train", "evil.yaml", "--algo", "sac", "--steps", "16", "--envs", "2", "--eval-every", "16",
                 "--no-predictor", "--no-compare"]) == 0
    assert not (tmp_path.parent / "escaped-sac-seed0").exists()
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["escaped-sac-seed0"]


@pytest.mark.parametrize("name, safe", [("../x", "x"), ("a/b", "a_b"), (".hidden", "hidden"), ("ok-1.2_x", "ok-1.2_x"),
                                        ("a b\tc", "a_b_c"), ("..", "_")])
def test_path_safe_names(name, safe):
    assert path_safe(name) == safe


@pytest.mark.parametrize("call", [
    lambda: marjam.parallel_env("approach").reset(seed=1.5),
    lambda: marjam.BatchedSimulator("approach", 2, seed="3"),
    lambda: marjam.BatchedSimulator("approach", 2.0),
    lambda: marjam.BatchedSimulator("approach", 1, seed=-1),
    lambda: marjam.BatchedSimulator("approach", 1, seed=True),
])
def test_seeds_and_counts_must_be_integers(call):
    with pytest.raises(InvalidInput, match="integer|at least"):
        call()


def test_resume_without_out_and_with_weights_but_no_scenario_are_refused(run, capsys):
    refused(["train", "--resume"], capsys, "--out")
    refused(["train", "--resume", "--out", run, "--weights", "0.5,0.5"], capsys, "--weights")


def test_resume_refuses_a_scenario_that_differs_from_the_run(run, capsys):
    refused(["train", "--resume", "--out", run, "approach"], capsys, "SCENARIO", "contradict")


# --- output paths of evaluations and replays -----------------------------------


def test_eval_refuses_save_episodes_into_a_file_before_evaluating(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    err = refused(["eval", "--policy", "hover", "--scenario", "approach", "--save-episodes", taken], capsys, taken)
    assert "--save-episodes" in err and taken.read_text() == "mine"


def test_run_refuses_a_rerun_save_into_a_folder(tmp_path, capsys):
    refused(["run", "approach", "--policy", "hover", "--episodes", "1", "--rerun", "save", tmp_path], capsys,
            "--rerun save", "folder")


def test_run_refuses_a_rerun_save_under_a_file(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    refused(["run", "approach", "--policy", "hover", "--episodes", "1", "--rerun", "save", tmp_path / "file" / "x.rrd"],
            capsys, "--rerun save")


def test_replay_refuses_a_png_path_that_is_a_folder_before_reading(tmp_path, capsys):
    episodes = tmp_path / "episodes"
    assert main(["run", "approach", "--policy", "hover", "--episodes", "1", "--save-episodes", str(episodes)]) == 0
    capsys.readouterr()
    refused(["replay", episodes, "--png", tmp_path], capsys, "--png", "folder")


def test_replay_of_a_seed_not_stored_lists_the_seeds_that_are(tmp_path, capsys):
    from marjam.cli.replay import seed_list

    episodes = tmp_path / "episodes"
    assert main(["run", "approach", "--policy", "hover", "--episodes", "3", "--save-episodes", str(episodes)]) == 0
    capsys.readouterr()
    refused(["replay", episodes, "--seed", "5", "--png", tmp_path / "x.png"], capsys,
            "no episode with seed 5; the seeds stored: 1000-1002")
    assert seed_list([3, 1000, 1001, 1002, 1004]) == "3, 1000-1002, 1004"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_output_folder_is_refused(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    refused(["train", "approach", "--out", locked / "run"], capsys, "not writable")


def test_bad_file_is_an_invalid_input():
    assert issubclass(BadFile, InvalidInput) and issubclass(InvalidInput, ValueError)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert path_safe("x") == "x"
