"""benchmarks/screen_compare.py: configurations compared over training seeds by the protocol's rule,
read from the committed screen records."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
RECORDS = ROOT / "experiments" / "records"
spec = importlib.util.spec_from_file_location("screen_compare", ROOT / "benchmarks" / "screen_compare.py")
screen_compare = importlib.util.module_from_spec(spec)
spec.loader.exec_module(screen_compare)


def _summary(mean, std, seeds=5):
    return {"episodes": seeds, "metrics": {"m": {"mean": mean, "std": std}}}


def test_the_verdict_reads_the_rule_both_ways():
    assert screen_compare.verdict(_summary(120, 1), _summary(100, 1), "m") == "above"
    assert screen_compare.verdict(_summary(100, 1), _summary(120, 1), "m") == "below"
    assert screen_compare.verdict(_summary(105, 1), _summary(100, 1), "m") == "level (its lead is within 10%)"
    assert screen_compare.verdict(_summary(100, 1), _summary(105, 1), "m") == "level (the other's lead is within 10%)"
    assert screen_compare.verdict(_summary(130, 40), _summary(100, 40), "m").startswith(
        "level (its lead is within two standard errors")


def test_the_screens_of_the_residual_as_recorded(capsys):
    pre_tanh, _, name = screen_compare.seed_values(RECORDS / "update-residual-pre-tanh", "approach", 40000,
                                                   None, "closing", "total_reward")
    assert name == "SAC-CVAE" and sorted(pre_tanh) == [0, 1, 2, 3, 4]
    assert pre_tanh[0] == pytest.approx(227.6, abs=0.05)  # benchmarks/README.md's table
    screen_compare.main(["approach", "40000", str(RECORDS / "update-residual-pre-tanh"),
                         str(RECORDS / "update-frozen-early"), str(RECORDS / "update-residual"), "--at", "closing"])
    out = capsys.readouterr().out
    assert "213.1 ± 10.6 (5 seeds) | 217.2 ± 14.4 (5 seeds) | 156.3 ± 11.4 (5 seeds)" in out
    assert "update-frozen-early: level (the other's lead is within 10%); 98.1% of its mean" in out
    assert "update-residual: above;" in out  # the collapsed action-space residual


def test_it_refuses_what_it_cannot_compare(capsys):
    with pytest.raises(SystemExit) as exit_:  # screening seeds against the claims runs' test seeds
        screen_compare.main(["approach", "40000", str(RECORDS / "update-residual-pre-tanh"),
                             f"{RECORDS / 'claims'}:SAC-CVAE", "--at", "closing"])
    assert "different seeds (1000, 3000)" in str(exit_.value.code)
    with pytest.raises(SystemExit) as exit_:  # the claims hold several methods there
        screen_compare.main(["approach", "40000", str(RECORDS / "update-residual-pre-tanh"), str(RECORDS / "claims")])
    assert "methods there:" in str(exit_.value.code) and "SAC-CVAE" in str(exit_.value.code)
    with pytest.raises(SystemExit) as exit_:
        screen_compare.main(["approach", "40000", str(RECORDS / "update-residual-pre-tanh")])
    assert exit_.value.code == 2
