"""The package's shape, in one place: no alias modules, and the import-linter contracts in
pyproject.toml hold (CI runs `lint-imports` too)."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "marjam"


def _sources():
    return sorted(PACKAGE.rglob("*.py"))


def test_no_module_is_an_alias_of_another():
    aliases = [str(path.relative_to(ROOT)) for path in _sources() if "sys.modules[__name__]" in path.read_text()]
    assert aliases == []


@pytest.mark.skipif(shutil.which("lint-imports") is None, reason="import-linter is a test extra")
def test_the_import_contracts_hold():
    done = subprocess.run(["lint-imports"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout
