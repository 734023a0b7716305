"""The package's shape: the old flat import paths still reach the moved modules (for one release),
and the import-linter contracts in pyproject.toml hold (CI runs `lint-imports` too)."""

import importlib
import shutil
import subprocess
from pathlib import Path

import pytest

MOVED = {"marjam.channels": "marjam.physics.channels", "marjam.energy": "marjam.physics.energy",
         "marjam.uav": "marjam.physics.uav", "marjam.eves": "marjam.physics.eves",
         "marjam.vessel": "marjam.physics.vessel", "marjam.reward": "marjam.physics.reward",
         "marjam.xp": "marjam.physics.autograd", "marjam.layout": "marjam.sim.layout",
         "marjam.kernel": "marjam.sim.kernel", "marjam.simulator": "marjam.sim.simulator",
         "marjam.report": "marjam.analysis.report", "marjam.claims": "marjam.analysis.claims",
         "marjam.pareto": "marjam.analysis.pareto", "marjam.upper_bound": "marjam.analysis.upper_bound",
         "marjam.report_figures": "marjam.analysis.figures", "marjam.figures": "marjam.episode_figure",
         "marjam.learning.policy": "marjam.learning.trained"}
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("old, new", sorted(MOVED.items()))
def test_an_old_import_path_is_the_moved_module_itself(old, new):
    assert importlib.import_module(old) is importlib.import_module(new)


def test_nothing_but_the_alias_stays_at_an_old_place():
    for old in MOVED:
        text = (ROOT / (old.replace(".", "/") + ".py")).read_text()
        assert "sys.modules[__name__] = _moved" in text and len(text.splitlines()) <= 7, old


@pytest.mark.skipif(shutil.which("lint-imports") is None, reason="import-linter is a test extra")
def test_the_import_contracts_hold():
    done = subprocess.run(["lint-imports"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout
