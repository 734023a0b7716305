"""The README runs as written: every ```python block on its own and every ```bash command, from a
folder that holds only the main job's run folder, with training budgets shrunk; every YAML
block loads.

A block the README marks with ``<!-- readme-test: not run (REASON) -->`` on the line before it is
skipped (a viewer, a cluster, a job another test runs); the set-up block's ``python3 -m venv``,
``. .venv/bin/activate``, ``pip install`` and ``pytest`` steps are what this environment already is,
so only its ``marjam`` command runs.  Budgets: every ``--steps N``, ``steps=N`` and
``total_timesteps=N`` is divided by `SHRINK` (at least 16 env steps), so a block that trains
trains for seconds.
"""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SHRINK = 500
SKIP = re.compile(r"<!-- readme-test: not run \((.+)\) -->")
SETUP_STEPS = ("python3 -m venv", ". .venv/bin/activate", "pip install", "python -m pytest")

pytestmark = pytest.mark.slow


def blocks(language):
    """[(line number, code)] of the README's fenced blocks in `language`, less the marked ones."""
    lines = README.read_text(encoding="utf-8").splitlines()
    found, i = [], 0
    while i < len(lines):
        if lines[i].strip() == f"```{language}":
            start, body = i + 1, []
            i += 1
            while lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            if not (start >= 2 and SKIP.search(lines[start - 2])):
                found.append((start, textwrap.dedent("\n".join(body))))
        i += 1
    return found


def shrink(code):
    def smaller(match):
        n = int(match.group(2).replace("_", ""))
        return f"{match.group(1)}{max(16, n // SHRINK)}"

    return re.sub(r"(--steps |\bsteps=|total_timesteps=)([\d_]+)", smaller, code)


def commands(code):
    """The shell commands of a bash block: comments dropped, set-up steps skipped."""
    out = []
    for line in code.splitlines():
        line = line.split(" #")[0].strip()
        if not line or line.startswith("#"):
            continue
        steps = [step.strip() for step in line.split("&&")]
        out += [step for step in steps if not step.startswith(SETUP_STEPS)]
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """An empty folder holding only the main job's run folder, `runs/approach-sac-cvae-seed0`."""
    root = tmp_path_factory.mktemp("readme")
    run(["marjam", "train", "approach", "--steps", "64", "--envs", "4", "--eval-every", "64", "--no-compare"], root)
    assert (root / "runs" / "approach-sac-cvae-seed0" / "checkpoint.pt").is_file()
    return root


def run(argv, cwd, shell=False):
    """Run as a user's shell would, with this interpreter's `marjam` and `python` first on PATH."""
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    env = {**os.environ, "PATH": path, "MPLBACKEND": "Agg"}
    done = subprocess.run(argv, cwd=cwd, shell=shell, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, f"{argv}\nstdout:\n{done.stdout[-3000:]}\nstderr:\n{done.stderr[-3000:]}"
    return done


def test_the_readme_has_blocks_of_each_kind():
    assert len(blocks("python")) >= 4 and len(blocks("bash")) >= 3 and len(blocks("yaml")) >= 2


@pytest.mark.parametrize("line, code", blocks("python"), ids=lambda v: f"line{v}" if isinstance(v, int) else "")
def test_every_python_block_runs_on_its_own(line, code, folder):
    script = folder / f"block_{line}.py"
    script.write_text(shrink(code))
    run([sys.executable, str(script)], folder)


@pytest.mark.parametrize("line, code", blocks("bash"), ids=lambda v: f"line{v}" if isinstance(v, int) else "")
def test_every_bash_command_runs(line, code, folder):
    for command in commands(shrink(code)):
        run(command, folder, shell=True)


@pytest.mark.parametrize("line, code", blocks("yaml"), ids=lambda v: f"line{v}" if isinstance(v, int) else "")
def test_every_yaml_block_is_a_valid_scenario_or_experiment(line, code, tmp_path):
    from ruamel.yaml import YAML

    from marjam.experiments import experiment_from_dict
    from marjam.scenario import scenario_from_dict

    data = YAML(typ="safe").load(code)
    if "algorithms" in data or "grids" in data:
        assert experiment_from_dict(data).runs
    else:
        assert scenario_from_dict(data).name == data["name"]
