"""Forged but self-consistent files (the checksum recomputed after the change) are refused by what
they hold, exit 2 naming the file and the tensor or array, never crashed on: checkpoints checked
against the networks they fill (`marjam.learning.trained`), episodes for finite values, valid codes
and sane meta (`marjam.episodes`), TorchRL's policy file checksummed and checked the same way."""

import io
import json
import shutil
import zipfile

import numpy as np
import pytest
import torch
from conftest import short_episode

from marjam.cli import main
from marjam.episodes import load_episode, save_episode
from marjam.errors import BadFile
from marjam.files import CHECKSUM_KEY, array_digest, read_tensors, write_tensors
from marjam.runs.folder import TORCHRL_POLICY_NAME


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A tiny trained SAC run (about 20 s)."""
    out = tmp_path_factory.mktemp("run")
    assert main(["train", "approach", "--algo", "sac", "--steps", "256", "--envs", "4", "--eval-every", "128",
                 "--eval-episodes", "2", "--learning-starts", "128", "--no-predictor", "--no-compare",
                 "--out", str(out)]) == 0
    return out


def forged(run, tmp_path, change):
    """A copy of `run` whose best.pt and checkpoint.pt went through `change(tree)` and were rewritten
    with `write_tensors`, which recomputes the checksum."""
    folder = tmp_path / "forged"
    shutil.copytree(run, folder)
    for name in ("best.pt", "checkpoint.pt"):
        tree = read_tensors(folder / name)
        change(tree)
        write_tensors(folder / name, tree)
    return folder


def networks(tree):
    return tree["agent"]["networks"]


def wrong_shape(tree):
    networks(tree)["value.0.weight"] = torch.zeros(256, 64)


def nan_weight(tree):
    networks(tree)["actor.net.0.weight"][0, 0, 0] = float("nan")


def negative_variance(tree):
    tree["normalisers"]["alice"]["var"][3] = -1.0


def wrong_dtype(tree):
    networks(tree)["value.2.bias"] = networks(tree)["value.2.bias"].double()


def bad_adam_moment(tree):
    tree["agent"]["optimizer"]["state"][0]["exp_avg"] = torch.zeros(3)


@pytest.mark.parametrize("change, named", [
    (wrong_shape, "agent.networks.value.0.weight"),
    (nan_weight, "agent.networks.actor.net.0.weight"),
    (negative_variance, "normalisers.alice: var"),
    (wrong_dtype, "agent.networks.value.2.bias"),
    (bad_adam_moment, "agent.optimizer.state.0.exp_avg"),
], ids=["shape", "nan", "variance", "dtype", "adam"])
def test_a_forged_checkpoint_is_refused_naming_the_file_and_the_tensor(run, tmp_path, capsys, change, named):
    folder = forged(run, tmp_path, change)
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "best.pt" in err and named in err, err
    assert main(["train", "approach", "--resume", "--out", str(folder), "--steps", "384"]) == 2
    err = capsys.readouterr().err
    assert "checkpoint.pt" in err and named in err, err


def test_the_untouched_run_still_evaluates(run, capsys):
    assert main(["eval", str(run), "--episodes", "1", "--json"]) == 0


# --- episodes -------------------------------------------------------------------


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory):
    return save_episode(short_episode("heuristic", slots=6), tmp_path_factory.mktemp("episode"))


def forge_episode(source, target, change_arrays=None, meta_text=None):
    """`source` rewritten to `target` with its arrays changed and/or its meta replaced, its checksum recomputed."""
    with np.load(source, allow_pickle=False) as data:
        arrays = {k: data[k].copy() for k in data.files if k not in ("meta", CHECKSUM_KEY)}
        text = str(data["meta"][()])
    if change_arrays:
        change_arrays(arrays)
    if meta_text is not None:
        text = meta_text(text)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(text), **{CHECKSUM_KEY: np.array(array_digest(text, arrays))},
                        **arrays)
    target.write_bytes(buffer.getvalue())
    return target


def with_meta(key, value):
    def change(text):
        meta = json.loads(text)
        meta[key] = value
        return json.dumps(meta)
    return change


def set_entry(name, index, value):
    def change(arrays):
        arrays[name][index] = value
    return change


@pytest.mark.parametrize("arrays, meta, named", [
    (set_entry("uav_pos", (2, 0, 1), np.nan), None, "uav_pos"),
    (set_entry("eve_pos", (1, 0, 0), np.inf), None, "eve_pos"),
    (set_entry("mu_pos", (0, 2), -np.inf), None, "mu_pos"),
    (set_entry("eve_estimate", (3, 0, 0), np.inf), None, "eve_estimate"),
    (set_entry("eve_estimate_kind", (2, 0), 9), None, "eve_estimate_kind"),
    (None, with_meta("policy", "$\\frac{"), "'policy'"),
    (None, with_meta("agents", ["alice", "jammer"]), "'agents'"),
    (None, with_meta("eves", ["x"]), "'eves'"),
    (None, lambda text: "[" * 100_000 + "]" * 100_000, "nested too deeply"),
], ids=["nan-uav", "inf-eve", "inf-mu", "inf-estimate", "code", "policy", "agents", "eves", "nesting"])
def test_a_forged_episode_is_refused_not_crashed_on(episode_file, tmp_path, capsys, arrays, meta, named):
    path = forge_episode(episode_file, tmp_path / episode_file.name, arrays, meta)
    with pytest.raises(BadFile, match=named.replace("$", r"\$").replace("[", r"\[")) as refused:
        load_episode(path)
    assert str(path) in str(refused.value)
    capsys.readouterr()
    assert main(["replay", str(path), "--png", str(tmp_path / "episode.png")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and named in err, err
    assert not (tmp_path / "episode.png").exists()


def test_an_episode_rewritten_unchanged_still_loads(episode_file, tmp_path):
    path = forge_episode(episode_file, tmp_path / episode_file.name)
    assert load_episode(path).slots == 6


# --- TorchRL's policy file --------------------------------------------------------


@pytest.fixture(scope="module")
def torchrl_run(tmp_path_factory):
    pytest.importorskip("torchrl")
    from marjam.runs.settings import TrainConfig
    from marjam.torchrl import MAPPOConfig, train_mappo

    out = tmp_path_factory.mktemp("torchrl")
    train_mappo("approach", MAPPOConfig(hidden=(32, 32), rollout_steps=128, epochs=1, minibatch_size=64),
                TrainConfig(steps=128, envs=4, eval_every=128, eval_episodes=1, learning_starts=64), out=out,
                progress=False)
    return out


def test_the_torchrl_policy_file_is_checksummed_safetensors(torchrl_run, tmp_path, capsys):
    path = torchrl_run / TORCHRL_POLICY_NAME
    tree = read_tensors(path)  # a safetensors file with a checksum
    assert set(tree) >= {"algorithm", "scenario", "actor", "policy_env_steps"}
    folder = tmp_path / "flipped"
    shutil.copytree(torchrl_run, folder)
    data = bytearray((folder / TORCHRL_POLICY_NAME).read_bytes())
    data[-3] ^= 0xFF
    (folder / TORCHRL_POLICY_NAME).write_bytes(bytes(data))
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "1"]) == 2
    assert "checksum mismatch" in capsys.readouterr().err


@pytest.mark.parametrize("change, named", [
    (lambda actor, k: actor.__setitem__(k, torch.zeros(3, 3)), "actor."),
    (lambda actor, k: actor[k].view(-1).__setitem__(0, float("nan")), "actor."),
], ids=["shape", "nan"])
def test_a_forged_torchrl_policy_is_refused_naming_the_tensor(torchrl_run, tmp_path, capsys, change, named):
    folder = tmp_path / "forged"
    shutil.copytree(torchrl_run, folder)
    tree = read_tensors(folder / TORCHRL_POLICY_NAME)
    key = next(k for k, v in tree["actor"].items() if v.is_floating_point() and v.numel() > 1)
    change(tree["actor"], key)
    write_tensors(folder / TORCHRL_POLICY_NAME, tree)
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert TORCHRL_POLICY_NAME in err and f"actor.{key}" in err, err


def test_an_older_torch_archive_policy_is_still_read_safely(torchrl_run, tmp_path, capsys):
    folder = tmp_path / "old"
    shutil.copytree(torchrl_run, folder)
    tree = read_tensors(folder / TORCHRL_POLICY_NAME)
    tree["actor"] = {k: torch.Size(v) if isinstance(v, list) else v for k, v in tree["actor"].items()}
    torch.save(tree, folder / TORCHRL_POLICY_NAME)  # the format written before: torch.save of the state dict
    assert zipfile.is_zipfile(folder / TORCHRL_POLICY_NAME)
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "1", "--json"]) == 0
    assert "without verifying it" in capsys.readouterr().err
