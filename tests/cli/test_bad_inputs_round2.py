"""Red team, round 2: inputs that are not regular files or are too large, nesting too deep for a
recursive parser, integers too big for a float, outputs that are not regular files, file modes,
rerun's own errors, and what a user trips on (names, folders, the environment's API, --fps).

Every refusal is exit 2 (or the library's ValueError/RuntimeError for the environment) with one
paragraph naming the file or flag; nothing here writes outside tmp_path.
"""

import argparse
import os
import socket
import stat
import threading
import time

import numpy as np
import pytest

import marjam
from marjam.cli import main
from marjam.cli.common import InvalidFlags, rerun_sink
from marjam.errors import BadFile, InvalidInput
from marjam.files import (
    MAX_CONFIG_BYTES,
    atomic_write,
    check_output_dir,
    check_output_file,
    read_bytes,
    read_json,
    read_jsonl,
    read_tensors,
    write_json,
)
from marjam.scenario import ScenarioError, load_scenario, scenario_from_dict

DEEP = 100_000  # lists inside one another: past every recursive parser's limit


def refused(argv, capsys, *named):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" not in err.split("marjam:")[-1][:30]
    assert len(err.strip().splitlines()) == 1, err  # one paragraph
    for name in named:
        assert str(name) in err, (name, err)
    return err


def fifo(path):
    """A FIFO at `path`; a helper thread opens it for writing once a reader opens it, and closes it,
    so that a reader that blocks on it (the bug) ends with an empty read instead of hanging the suite."""
    os.mkfifo(path)

    def release():
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:  # ENXIO: no reader yet
                time.sleep(0.05)
                continue
            os.close(fd)
            return

    threading.Thread(target=release, daemon=True).start()
    return path


# --- 1. inputs are regular files of a sane size ------------------------------------------------


def test_check_refuses_a_fifo_without_reading_it(tmp_path, capsys):
    path = fifo(tmp_path / "scenario.yaml")
    err = refused(["check", path], capsys, path)
    assert "FIFO" in err and "not a regular file" in err


def test_read_bytes_refuses_a_fifo_and_a_folder_naming_them(tmp_path):
    path = fifo(tmp_path / "run.json")
    with pytest.raises(BadFile, match="FIFO.*not a regular file"):
        read_json(path, "run record")
    with pytest.raises(BadFile, match="a folder"):
        read_bytes(tmp_path, "episode file")


def test_a_scenario_file_over_its_size_limit_is_refused_unread(tmp_path, capsys):
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as f:
        f.truncate(MAX_CONFIG_BYTES + 1)  # sparse: takes no disk
    err = refused(["check", path], capsys, path)
    assert "larger than the 4 MiB a scenario file may take" in err


def test_read_bytes_reads_at_most_its_limit(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_bytes(b"x" * 101)
    with pytest.raises(BadFile, match="larger than"):
        read_bytes(path, "metrics file", limit=100)
    assert read_bytes(path, "metrics file", limit=101) == b"x" * 101


def test_is_tensor_file_refuses_a_fifo_instead_of_blocking(tmp_path):
    from marjam.files import is_tensor_file

    path = fifo(tmp_path / "checkpoint.pt")
    with pytest.raises(BadFile, match="FIFO"):
        is_tensor_file(path)


# --- 2. nesting too deep ----------------------------------------------------------------------------


def test_a_deeply_nested_scenario_is_refused_not_a_recursion_error(tmp_path, capsys):
    path = tmp_path / "deep.yaml"
    path.write_text("[" * DEEP + "]" * DEEP)
    assert "nested too deeply" in refused(["check", path], capsys, path)


def test_deeply_nested_json_records_and_lines_are_refused_naming_the_file(tmp_path):
    record = tmp_path / "run.json"
    record.write_text('{"a": ' + "[" * DEEP + "]" * DEEP + "}")
    with pytest.raises(BadFile, match="run.json: nested too deeply"):
        read_json(record, "run record")
    lines = tmp_path / "metrics.jsonl"
    lines.write_text('{"env_steps": 1}\n' + "[" * DEEP + "]" * DEEP + "\n")
    with pytest.raises(BadFile, match="metrics.jsonl: line 2: nested too deeply"):
        read_jsonl(lines, "metrics file")


def test_a_tensor_file_with_a_deep_tree_is_refused_before_its_checksum(tmp_path):
    import torch
    from safetensors.torch import save

    path = tmp_path / "checkpoint.pt"
    path.write_bytes(save({"t0": torch.zeros(1)}, metadata={"tree": "[" * DEEP + "]" * DEEP, "sha256": "0"}))
    with pytest.raises(BadFile, match="checkpoint.pt: nested too deeply"):
        read_tensors(path, "checkpoint")


def test_the_validator_refuses_data_nested_too_deeply():
    from marjam.validation import shown

    deep = []
    for _ in range(DEEP):
        deep = [deep]
    assert len(shown(deep)) <= 80
    with pytest.raises(ScenarioError, match="time.slots"):
        scenario_from_dict({"time": {"slots": deep}})


# --- 3. integers too big for a float ------------------------------------------------------------------


def test_an_integer_too_big_for_a_float_gets_the_fields_bound(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    path.write_text(f"time:\n  slot_s: {10 ** 400}\n")
    err = refused(["check", path], capsys, path, "time.slot_s")
    assert "must be <= 60" in err and "digits" in err


@pytest.mark.parametrize("data, reason", [
    ({"time": {"slots": 10 ** 400}}, "must be <= 10,000"),
    ({"time": {"slot_s": -10 ** 400}}, "must be > 0"),
    ({"seed": 10 ** 30}, "must be <= 4,294,967,295"),
])
def test_out_of_range_integers_are_refused_by_their_bound(data, reason):
    with pytest.raises(ScenarioError, match=reason):
        scenario_from_dict(data)


def test_an_unbounded_integer_field_refuses_what_a_64_bit_integer_cannot_hold():
    from marjam.experiments.grid import experiment_from_dict

    base = dict(name="x", scenarios=["approach"], algorithms=["hover"], budgets=[256], seeds=[0])
    with pytest.raises(InvalidInput, match="seeds.*too large: must be <= 9,223,372,036,854,775,807"):
        experiment_from_dict({**base, "seeds": [10 ** 400]})
    with pytest.raises(InvalidInput, match="algo_config.sac.lr.*must be <= 1"):
        experiment_from_dict({**base, "algorithms": ["sac"], "algo_config": {"sac": {"lr": 10 ** 400}}})


def test_an_integer_of_more_digits_than_python_prints_is_refused(tmp_path, capsys):
    path = tmp_path / "digits.yaml"
    path.write_text("time:\n  slots: 1" + "0" * 5000 + "\n")
    assert "4,300 digits" in refused(["check", path], capsys, path)


# --- 4. outputs never replace what is not a regular file ----------------------------------------------


def test_atomic_write_refuses_to_replace_a_fifo(tmp_path):
    path = tmp_path / "out.png"
    os.mkfifo(path)
    with pytest.raises(InvalidInput, match="FIFO"):
        atomic_write(path, b"data")
    assert stat.S_ISFIFO(os.stat(path).st_mode)
    assert os.listdir(tmp_path) == ["out.png"]  # no temporary left


def test_replay_refuses_a_png_that_is_a_fifo_before_reading(tmp_path, capsys):
    target = tmp_path / "null"
    os.mkfifo(target)
    refused(["replay", tmp_path / "missing", "--png", target], capsys, "--png", target)
    assert stat.S_ISFIFO(os.stat(target).st_mode)


def test_an_output_folder_that_cannot_be_made_is_refused_up_front():
    # /proc passes os.access for root, but nothing can be made there; nothing is written either way
    with pytest.raises(InvalidInput, match="cannot be written to|not writable"):
        check_output_dir("/proc/marjam-test-never-made/episodes", "--save-episodes")
    with pytest.raises(InvalidInput, match="cannot be written to|not writable"):
        check_output_file("/proc/marjam-test-never-made/x.rrd", "--rerun save")


def test_check_output_proves_the_folder_and_leaves_nothing(tmp_path):
    check_output_file(tmp_path / "new" / "deeper" / "x.rrd", "--rerun save")
    check_output_dir(tmp_path / "episodes", "--save-episodes")
    (tmp_path / "kept").mkdir()
    check_output_dir(tmp_path / "kept", "--out")
    assert sorted(os.listdir(tmp_path)) == ["kept"] and os.listdir(tmp_path / "kept") == []
    with open(tmp_path / "file", "w"):
        pass
    with pytest.raises(InvalidInput, match="is a file"):
        check_output_dir(tmp_path / "file" / "below", "--out")


def test_rerun_save_into_a_folder_that_does_not_exist_is_written(tmp_path, capsys):
    pytest.importorskip("rerun")
    from conftest import short_episode
    from marjam.episodes import save_episode

    episode = save_episode(short_episode("hover", slots=3), tmp_path / "episodes")
    target = tmp_path / "not" / "yet" / "there.rrd"
    assert main(["replay", str(episode), "--rerun", "save", str(target)]) == 0
    assert target.is_file()


# --- 5. modes ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_get_the_mode_the_umask_gives(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        atomic_write(tmp_path / "a.txt", "text")
        write_json(tmp_path / "run.json", {"a": 1})
    finally:
        os.umask(old)
    for name in ("a.txt", "run.json"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == mode, name


# --- 6. rerun's errors, wrapped -------------------------------------------------------------------------


def _rerun_args(*words):
    return argparse.Namespace(rerun=list(words))


def test_a_rerun_serve_port_in_use_is_refused_before_any_work():
    with socket.socket() as taken:
        taken.bind(("", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(InvalidFlags, match=f"gRPC port {port} is in use"):
            rerun_sink(_rerun_args("serve", str(port)))
        free = socket.socket()
        free.bind(("", 0))
        grpc = free.getsockname()[1]
        free.close()
        with pytest.raises(InvalidFlags, match=f"web viewer port {port} is in use"):
            rerun_sink(_rerun_args("serve", str(grpc), str(port)))


@pytest.mark.parametrize("url", ["not a url", "http://127.0.0.1:9876"])
def test_a_bad_rerun_url_is_refused(url):
    with pytest.raises(InvalidFlags, match="not a rerun viewer's URL"):
        rerun_sink(_rerun_args("connect", url))


def test_rerun_serve_refuses_a_port_of_thousands_of_digits():
    with pytest.raises(InvalidFlags, match="TCP ports"):
        rerun_sink(_rerun_args("serve", "9" * 5000))


def test_rerun_library_errors_become_one_paragraph_refusals():
    pytest.importorskip("rerun")
    from marjam.viz.rerun import open_recording

    with pytest.raises(InvalidInput, match="rerun connect not a url: rerun refused it"):
        open_recording("connect", "not a url", announce=lambda line: None)


# --- 7. what a user trips on ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["a\x1b[31mred", "two\nlines", "tab\there", "rtl\u202eevil", "line\u2028sep"])
def test_control_characters_in_a_scenario_name_are_refused(name):
    with pytest.raises(ScenarioError, match="name: .*control character"):
        scenario_from_dict({"name": name})


def test_a_scenario_name_of_letters_digits_spaces_and_punctuation_is_kept():
    assert scenario_from_dict({"name": "Approach (v2) - ü, 5 km"}).name == "Approach (v2) - ü, 5 km"


def test_a_folder_named_like_a_shipped_scenario_does_not_shadow_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "approach").mkdir()
    (tmp_path / "approach.yaml").mkdir()
    assert load_scenario("approach").name == "approach"
    assert load_scenario("approach.yaml").name == "approach"
    assert main(["check", "approach"]) == 0
    capsys.readouterr()
    (tmp_path / "other").mkdir()
    refused(["check", "other"], capsys, "other", "a folder, not a scenario file")


def test_step_before_reset_says_call_reset_first():
    env = marjam.parallel_env("approach", seed=0)
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step({a: np.zeros(4) for a in env.possible_agents})


def test_an_action_for_an_unknown_agent_is_refused_naming_it():
    env = marjam.parallel_env("approach", seed=0)
    env.reset(seed=0)
    actions = {a: np.zeros(4) for a in env.agents} | {"bob_7": np.zeros(4)}
    with pytest.raises(ValueError, match="bob_7"):
        env.step(actions)
    env.step({a: np.zeros(4) for a in env.agents})  # the state was left as it was


def test_the_aec_env_refuses_a_nan_action_at_once_and_goes_on():
    env = marjam.env("approach", seed=0)
    env.reset(seed=0)
    first = env.agent_selection
    with pytest.raises(ValueError, match=f"{first}.*not finite"):
        env.step(np.full(4, np.nan))
    assert env.agent_selection == first
    for _ in env.agents:  # a finite action each, and the slot is stepped
        env.step(np.zeros(4))
    assert env.agent_selection == first and env.infos[first].get("slot") == 1


def test_replay_bounds_fps(tmp_path, capsys):
    assert main(["replay", str(tmp_path), "--video", str(tmp_path / "a.gif"), "--fps", "1000"]) == 2
    assert "--fps: must be at most 120" in capsys.readouterr().err


def test_an_experiment_file_or_notes_that_are_a_fifo_are_refused_not_waited_on(tmp_path, capsys):
    import os

    from marjam.cli import main

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert main(["experiment", str(fifo)]) == 2
    assert "a FIFO (named pipe), not a regular file: the experiment file must be one" in capsys.readouterr().err
    assert main(["train", "approach", "--config", str(fifo)]) == 2
    assert "not a regular file: the training config file must be one" in capsys.readouterr().err
