"""The `marjam` command line (docs/MODEL.md, "Evaluation protocol"): subcommands, output and exit statuses."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from marjam.cli import common as cli_common
from marjam.cli import main

PROTOCOL_METRICS = {"total_reward", "total_secrecy_rate", "min_total_secrecy_rate", "total_secrecy_rate_unclipped",
                  "min_total_secrecy_rate_unclipped", "total_energy_j", "rate_violations", "interference_violations"}


def write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def assert_spec12_shape(results, policy, episodes, seed):
    assert (results["scenario"], results["policy"], results["episodes"], results["seed"]) == (
        "approach", policy, episodes, seed)
    assert set(results["metrics"]) == PROTOCOL_METRICS
    for summary in results["metrics"].values():
        assert set(summary) == {"mean", "std", "min", "max"}
    assert [row["seed"] for row in results["per_episode"]] == list(range(seed, seed + episodes))
    assert all(PROTOCOL_METRICS <= set(row) for row in results["per_episode"])


def test_scenarios_lists_the_shipped_scenarios_with_a_summary(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["approach", "budget", "extended", "extended_10x10", "extended_5x5",
                                                  "random_walk", "retreat"]
    extended = lines[2]
    assert "J = 3 jammer(s)" in extended and "M = 3 Eve(s) (approach, retreat, random_walk)" in extended
    assert "jamming on" in extended and "budget" not in extended  # 100 x 4 mW = 400 mW: it cannot bind
    assert lines[1].endswith("the budget binds: it runs out after 20 full-power slots")


def test_check_says_when_the_budget_binds(tmp_path, capsys):
    assert main(["check", "approach"]) == 0
    assert "the budget cannot bind" in capsys.readouterr().out
    path = write(tmp_path, "name: tight\nconstraints: {p_max_mw: 8, p_total_mw: 300}\n")
    assert main(["check", str(path)]) == 0
    assert "the budget binds: it runs out after 37 full-power slots" in capsys.readouterr().out  # 300 / 8 = 37.5


def test_check_prints_the_summary_of_a_valid_file(tmp_path, capsys):
    path = write(tmp_path, "name: harbour\n"
                           "eves:\n  - {pattern: retreat}\n  - {pattern: static, start: [100, 100, 60]}\n")
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"scenario harbour (from {path})")
    assert "M = 2 Eve(s)" in out and "eve_1: static from (100, 100, 60) m" in out


def test_check_shows_every_setting_a_file_changes_beyond_the_summary(tmp_path, capsys):
    path = write(tmp_path, "name: mine\nobservation: {eve_detect_prob: 0.5}\nvessel: {sea_state: {wind_speed_mps: 12.0}}\n")
    assert main(["check", str(path)]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last == ("  other settings off their defaults (each key's suffix is its unit): vessel.sea_state.wind_speed_mps "
                    "12 (default 5), observation.eve_detect_prob 0.5 (default 0.8)")
    assert main(["check", "approach"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].endswith(": none")


def test_check_reports_every_error_of_a_file_one_line_each(tmp_path, capsys):
    path = write(tmp_path, "name: bad\ntime: {slots: 0}\nobservation: {eve_detect_prob: 2}\nbogus: 1\n", "bad.yaml")
    assert main(["check", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert [line.split(": ")[2] for line in lines] == ["bogus", "time.slots", "observation.eve_detect_prob"]
    assert all(line.startswith(f"marjam: {path}: ") for line in lines)


def test_check_refuses_an_invalid_file_with_the_key_path_and_status_2(tmp_path, capsys):
    path = write(tmp_path, "bobs:\n  - {box: {min: [300, 400, 50], max: [200, 500, 70]}}\n", "bad.yaml")
    assert main(["check", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert str(path) in captured.err and "bobs[0].box.min" in captured.err and "min exceeds max" in captured.err
    assert "Traceback" not in captured.err
    assert len(captured.err.strip().splitlines()) == 1  # one paragraph


def test_check_refuses_a_yaml_syntax_error_naming_the_line(tmp_path, capsys):
    path = write(tmp_path, "name: x\nbobs: [\n", "broken.yaml")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "broken.yaml" in err and "line" in err and "not valid YAML" in err and "Traceback" not in err


def test_run_json_prints_the_spec12_object_alone(capsys):
    assert main(["run", "approach", "--policy", "hover", "--episodes", "2", "--json"]) == 0
    captured = capsys.readouterr()
    results = json.loads(captured.out)
    assert_spec12_shape(results, "hover", 2, 1000)
    # Hover: 2 UAVs x 100 slots x 168.49 W x 1 s, in every episode.
    assert results["metrics"]["total_energy_j"]["mean"] == pytest.approx(33698.0, rel=1e-6)


def test_run_prints_a_table_with_units_by_default(capsys):
    assert main(["run", "approach", "--policy", "nojam", "--episodes", "2", "--seed", "7"]) == 0
    out = capsys.readouterr().out
    assert "scenario approach, policy nojam: 2 episodes (seeds 7-8)" in out
    assert "16,849.00 ± 0.00 J" in out  # Alice alone: 100 slots x 168.49 W
    assert "bit/s/Hz" in out and "slots" in out


def test_run_weights_override_the_scenarios(capsys):
    assert main(["run", "approach", "--policy", "hover", "--episodes", "2", "--json", "--weights", "1,0"]) == 0
    weighted = json.loads(capsys.readouterr().out)["metrics"]
    # w_energy = 0 leaves reward = w1 C_s minus penalties; hover has none on this scenario's seeds.
    assert weighted["total_reward"]["mean"] == pytest.approx(weighted["total_secrecy_rate"]["mean"])


@pytest.mark.slow
def test_the_console_script_writes_json_to_stdout_and_progress_to_stderr():
    script = Path(sys.executable).with_name("marjam")
    done = subprocess.run([str(script), "run", "approach", "--policy", "random", "--episodes", "2", "--seed", "3",
                           "--json"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert_spec12_shape(json.loads(done.stdout), "random", 2, 3)
    assert "slot" in done.stderr  # the tqdm bar


@pytest.mark.parametrize("argv, message", [
    (["run", "no_such_scenario", "--policy", "hover"], "not a shipped scenario"),
    (["run", "approach", "--policy", "hover", "--episodes", "0"], "must be at least 1, got 0"),
    (["run", "approach", "--policy", "telepathy"], "invalid choice: 'telepathy'"),
    (["run", "approach"], "--policy"),
    (["fly"], "invalid choice: 'fly'"),
])
def test_invalid_input_exits_2_with_a_message_and_no_traceback(argv, message, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err and "Traceback" not in captured.err and captured.out == ""


def test_any_other_failure_exits_1_with_the_traceback_only_under_marjam_debug(monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError("the simulator caught fire")

    monkeypatch.setattr(cli_common, "evaluate", broken)  # what `marjam run` evaluates with
    argv = ["run", "approach", "--policy", "hover", "--episodes", "1"]
    monkeypatch.delenv("MARJAM_DEBUG", raising=False)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "the simulator caught fire" in err and "Traceback" not in err
    monkeypatch.setenv("MARJAM_DEBUG", "1")
    assert main(argv) == 1
    assert "Traceback" in capsys.readouterr().err


# --- train and eval --------------------------------------------------------------

TINY_TRAIN = ["--steps", "64", "--envs", "4", "--no-predictor", "--eval-every", "64"]


def test_train_writes_a_run_folder_that_eval_reads(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "approach", "--algo", "sac", *TINY_TRAIN, "--out", str(run), "--no-compare"]) == 0
    for name in ("checkpoint.pt", "metrics.jsonl", "config.json", "eval.json"):
        assert (run / name).is_file(), name
    line = json.loads((run / "metrics.jsonl").read_text().splitlines()[-1])
    assert line["env_steps"] == 64 and "total_reward" in line["eval"]
    capsys.readouterr()
    assert main(["eval", str(run), "--episodes", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["policy"] == "sac" and result["episodes"] == 2 and result["seed"] == 1000
    assert set(result["metrics"]) >= {"total_reward", "total_secrecy_rate", "total_energy_j"}
    assert main(["eval", str(run / "checkpoint.pt"), "--episodes", "1"]) == 0
    assert main(["eval", str(run), "--scenario", "extended"]) == 2  # other agents than it was trained for
    assert "differ" in capsys.readouterr().err


@pytest.mark.parametrize("algo", ["ddpg", "td3", "ppo"])
def test_every_baseline_trains_and_evaluates_from_the_command_line(algo, tmp_path, capsys):
    run = tmp_path / algo
    assert main(["train", "approach", "--algo", algo, *TINY_TRAIN, "--out", str(run), "--no-compare"]) == 0
    assert json.loads((run / "config.json").read_text())["train"]["algo"] == algo
    capsys.readouterr()
    assert main(["eval", str(run), "--episodes", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["policy"] == algo


def test_no_jamming_trains_alice_alone_and_evaluates_without_jammers(tmp_path, capsys):
    run = tmp_path / "nojam"
    assert main(["train", "approach", "--no-jamming", *TINY_TRAIN, "--out", str(run), "--no-compare"]) == 0
    assert json.loads((run / "config.json").read_text())["scenario"]["jamming"] is False
    capsys.readouterr()
    assert main(["eval", str(run), "--episodes", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert all(row["interference_violations"] == 0 for row in result["per_episode"])
    assert "total_secrecy_rate_unclipped" in result["metrics"]
    jamming_run = tmp_path / "jam"
    assert main(["train", "approach", *TINY_TRAIN, "--out", str(jamming_run), "--no-compare"]) == 0
    capsys.readouterr()
    assert main(["eval", str(jamming_run), "--no-jamming"]) == 2
    assert "trained with jamming on" in capsys.readouterr().err


def test_run_and_eval_take_no_jamming_for_any_named_policy(capsys):
    assert main(["eval", "--policy", "hover", "--scenario", "approach", "--no-jamming", "--episodes", "1",
                 "--json"]) == 0
    hover_alone = json.loads(capsys.readouterr().out)
    assert main(["run", "approach", "--policy", "nojam", "--episodes", "1", "--json"]) == 0
    nojam = json.loads(capsys.readouterr().out)
    assert hover_alone["metrics"] == nojam["metrics"]  # nojam is hover with the jammers absent


def test_train_ends_with_the_policy_beside_random_and_hover(tmp_path, capsys):
    assert main(["train", "approach", "--algo", "sac-cvae", *TINY_TRAIN, "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "sac-cvae" in out and "random" in out and "hover" in out and "evaluation protocol" in out


def test_train_ends_beside_the_policies_compare_with_names_in_its_order(tmp_path, capsys):
    assert main(["train", "approach", "--algo", "sac", *TINY_TRAIN, "--eval-episodes", "2", "--out", str(tmp_path / "r"),
                 "--compare-with", "heuristic,random"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.strip().startswith("metric"))
    assert header.split()[1:] == ["sac", "heuristic", "random"]
    assert "sac vs heuristic (the evaluation protocol's rule)" in out and "hover" not in out
    assert main(["train", "approach", "--compare-with", "heuristic,bogus"]) == 2
    assert "expected distinct names from random,hover,heuristic,greedy" in capsys.readouterr().err


def test_eval_takes_a_named_policy_instead_of_a_checkpoint(capsys):
    assert main(["eval", "--policy", "hover", "--scenario", "approach", "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["policy"] == "hover"


@pytest.mark.parametrize("argv", [["eval"], ["eval", "/no/such/run"], ["eval", "--policy", "hover"], ["train"],
                                  ["train", "--resume"], ["train", "approach", "--weights", "0.6"],
                                  ["train", "approach", "--algo", "a2c"],
                                  ["train", "--resume", "--out", "/no/such/run"]])
def test_bad_train_and_eval_input_exits_2_without_a_traceback(argv, capsys):
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_asking_for_cuda_without_a_gpu_is_an_input_error(tmp_path, capsys, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert main(["train", "approach", *TINY_TRAIN, "--device", "cuda", "--out", str(tmp_path / "r")]) == 2
    assert "CUDA" in capsys.readouterr().err


def test_version_prints_the_installed_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0 and capsys.readouterr().out == f"marjam {version('marjam')}\n"
    import marjam

    assert version("marjam") == marjam.__version__
