"""The preset-at-budget benchmark's verdict: the evaluation protocol's rule over the seeds both subjects ran, and
its report from the records."""

import importlib.util
from pathlib import Path

import pytest

from marjam.files import write_json

spec = importlib.util.spec_from_file_location("preset_at_budget",
                                              Path(__file__).parents[2] / "benchmarks" / "preset_at_budget.py")
pab = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pab)


def _run(subject, seed, reward, secrecy=100.0):
    return {"subject": subject, "label": pab.SUBJECTS[subject].label, "scenario": "approach", "steps": 400_000,
            "seed": seed, "final_policy": "last" if subject == "paper" else "best", "final_policy_env_steps": 400_000,
            "curve": [{"env_steps": 2000, "wall_s": 10.0, "total_reward": reward}],
            "test": {"total_reward": {"mean": reward}, "total_secrecy_rate": {"mean": secrecy}},
            "test_per_episode": [reward] * 10, "total_s": 600.0}


def test_the_preset_is_above_only_when_clear_of_10_percent_and_two_standard_errors():
    defaults = [_run("defaults", s, r) for s, r in enumerate((100.0, 102.0, 98.0))]
    clear = [_run("paper", s, r) for s, r in enumerate((130.0, 131.0, 129.0))]
    noisy = [_run("paper", s, r) for s, r in enumerate((60.0, 200.0, 130.0))]  # mean 130, but spread
    close = [_run("paper", s, r) for s, r in enumerate((108.0, 109.0, 107.0))]  # within 10%
    assert pab.verdicts({"paper": clear, "defaults": defaults})[1]["total_reward"] == (True, False, 130.0, 100.0)
    assert pab.verdicts({"paper": noisy, "defaults": defaults})[1]["total_reward"][0] is False
    assert pab.verdicts({"paper": close, "defaults": defaults})[1]["total_reward"][0] is False
    assert pab.verdicts({"paper": defaults, "defaults": clear})[1]["total_reward"][:2] == (False, True)
    assert pab.verdicts({"paper": noisy, "defaults": defaults})[1]["total_reward"][1] is False  # nor below


def test_the_verdict_reads_only_the_seeds_both_subjects_ran():
    defaults = [_run("defaults", s, 100.0 + s) for s in range(3)]
    paper = [_run("paper", 0, 300.0)]  # seeds 1 and 2 not run yet
    seeds, out = pab.verdicts({"paper": paper, "defaults": defaults})
    assert seeds == [0]
    assert out["total_reward"][2:] == (300.0, 100.0)


def test_the_report_tables_every_record_and_states_the_verdict(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(pab, "RECORDS", tmp_path)
    monkeypatch.setattr(pab, "FIGURE", tmp_path / "figure.png")
    for r in [_run("defaults", s, 100.0 + s) for s in range(3)] + [_run("paper", s, 90.0 + s) for s in range(2)]:
        write_json(pab.record_path(r["scenario"], r["subject"], r["steps"], r["seed"]), r)
    pab.report(None)
    out = capsys.readouterr().out
    assert out.count("| marjam SAC-CVAE (defaults) |") == 3 and out.count("| marjam SAC-CVAE (paper preset) |") == 2
    assert "Over seeds 0, 1 (the evaluation protocol's rule, over seeds; the target reads 3)" in out
    # 100.5 against 90.5 is 11% ahead with a standard error of 0.7: the defaults above, by the same rule
    assert ("the preset's 90.5 against the defaults' 100.5: the preset **not above** the defaults; "
            "the defaults **above** the preset") in out
    assert (tmp_path / "figure.png").is_file()


def test_an_unknown_subject_is_refused_before_anything_trains(tmp_path, monkeypatch):
    monkeypatch.setattr(pab, "RECORDS", tmp_path)
    with pytest.raises(SystemExit, match="unknown subject"):
        pab.main(["run", "--subjects", "defaults,sb3", "--seeds", "0"])
