"""benchmarks/jammer_power.py: the heuristic's reward against its jammers' fixed power."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
spec = importlib.util.spec_from_file_location("jammer_power", ROOT / "benchmarks" / "jammer_power.py")
jammer_power = importlib.util.module_from_spec(spec)
spec.loader.exec_module(jammer_power)


def test_a_silent_jammer_loses_what_a_whisper_drowns():
    rows = jammer_power.sweep("approach", (0.0, 0.02, 4.0), episodes=2)
    (silent, p_silent, off), (_, p_whisper, whisper), (_, p_full, full) = rows
    assert (p_silent, p_whisper, p_full) == pytest.approx((-1.0, -0.99, 1.0))
    secrecy = [m["total_secrecy_rate"]["mean"] for m in (off, whisper, full)]
    assert secrecy[0] < secrecy[2] < secrecy[1]  # power 0 worst, 0.5% of P_max best of the three


def test_the_table_and_its_refusals(capsys):
    jammer_power.main(["approach", "--powers", "0.02", "--episodes", "1"])
    out = capsys.readouterr().out
    assert "| 0.02 mW | -0.9900 |" in out and "bit/s/Hz" in out
    for bad in (["--powers", "a,b"], ["--powers", "-1"], ["--episodes", "0"]):
        with pytest.raises(SystemExit) as exit_:
            jammer_power.main(bad)
        assert exit_.value.code == 2
