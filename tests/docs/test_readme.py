"""The README and its pages under docs/ run as written: every ```python block on its own and every
```bash command, from a folder that holds only the main job's run folder, with training budgets
shrunk; every YAML block loads.  The README stays a front page (at most `README_MAX_LINES` lines),
and every relative link in it, in CONTRIBUTING.md and in docs/*.md resolves: to a file that
exists and, for a ``#anchor`` into a markdown file, to one of its headings; every page under docs/
can be reached from the README by links.

The pages run are the README's and every docs/*.md but the generated results page and its notes
(`NOT_RUN`: their commands restore and report the committed records, which other tests cover).  A
block a page marks with ``<!-- readme-test: not run (REASON) -->`` on the line before it is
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
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
README_MAX_LINES = 300
NOT_RUN = {"RESULTS.md", "results_notes.md", "MODEL.md"}
APPENDED = {"results_notes.md"}  # read as the end of RESULTS.md (`marjam report --notes`)
PAGES = [README] + sorted(p for p in (ROOT / "docs").glob("*.md") if p.name not in NOT_RUN)
LINKED = [README, ROOT / "CONTRIBUTING.md"] + sorted((ROOT / "docs").glob("*.md"))
SHRINK = 500
SKIP = re.compile(r"<!-- readme-test: not run \((.+)\) -->")
SETUP_STEPS = ("python3 -m venv", ". .venv/bin/activate", "pip install", "python -m pytest")


def name(page):
    return page.relative_to(ROOT).as_posix()


def blocks(language, pages=PAGES):
    """[(page, line number, code)] of the pages' fenced blocks in `language`, less the marked ones."""
    found = []
    for page in pages:
        lines = page.read_text(encoding="utf-8").splitlines()
        i = 0
        while i < len(lines):
            if lines[i].strip() == f"```{language}":
                start, body = i + 1, []
                i += 1
                while lines[i].strip() != "```":
                    body.append(lines[i])
                    i += 1
                if not (start >= 2 and SKIP.search(lines[start - 2])):
                    found.append((name(page), start, textwrap.dedent("\n".join(body))))
            i += 1
    return found


def params(language):
    """The blocks in `language` as test parameters, each named by its page and line."""
    return [pytest.param(*block, id=f"{block[0]}:{block[1]}") for block in blocks(language)]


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
    """A folder holding only the main job's run folder, `runs/approach-sac-cvae-seed0`, and the shipped
    `experiments/` (the commands name its files, as from a checkout)."""
    root = tmp_path_factory.mktemp("readme")
    (root / "experiments").symlink_to(ROOT / "experiments", target_is_directory=True)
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


def test_the_readme_and_its_pages_have_blocks_of_each_kind():
    assert len(blocks("python")) >= 4 and len(blocks("bash")) >= 3 and len(blocks("yaml")) >= 2
    assert blocks("bash", [README]), "the README's own commands (the main job, the tests) must run"


@pytest.mark.slow
@pytest.mark.parametrize("page, line, code", params("python"))
def test_every_python_block_runs_on_its_own(page, line, code, folder):
    script = folder / f"block_{page.replace('/', '_').replace('.', '_')}_{line}.py"
    script.write_text(shrink(code))
    run([sys.executable, str(script)], folder)


@pytest.mark.slow
@pytest.mark.parametrize("page, line, code", params("bash"))
def test_every_bash_command_runs(page, line, code, folder):
    for command in commands(shrink(code)):
        run(command, folder, shell=True)


@pytest.mark.slow
@pytest.mark.parametrize("page, line, code", params("yaml"))
def test_every_yaml_block_is_a_valid_scenario_or_experiment(page, line, code, tmp_path):
    from ruamel.yaml import YAML

    from marjam.experiments import experiment_from_dict
    from marjam.scenario import scenario_from_dict

    data = YAML(typ="safe").load(code)
    if "algorithms" in data or "grids" in data:
        assert experiment_from_dict(data).runs
    else:
        assert scenario_from_dict(data).name == data["name"]


# -- the front page and its links ------------------------------------------------------------------

LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def prose(text):
    """A markdown text with its fenced blocks and inline code blanked, newlines kept (so offsets keep
    their line numbers); a code span may run over lines, as a link's text may."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            lines.append("")
        else:
            lines.append("" if fenced else line)
    return re.sub(r"`(?:[^`\n]|\n(?![ \t]*\n))*`", lambda m: re.sub(r"[^\n]", " ", m.group()), "\n".join(lines))


def slug(heading):
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().rstrip("#").strip())  # links: their text
    text = re.sub(r"<[^>]+>", "", text).lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LMN")
    return kept.replace(" ", "-")


def anchors(page):
    """Every anchor a markdown page offers: its headings' (a repeated one gets -1, -2, ...) and ids."""
    found, seen, fenced = set(), {}, False
    text = page.read_text(encoding="utf-8")
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced and (m := re.match(r"^ {0,3}#{1,6}\s+(.*)$", line)):
            base = slug(m.group(1))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    found |= set(re.findall(r"<a\s+(?:id|name)=\"([^\"]+)\"", text))
    return found


def links(page):
    """[(line number, target)] of a page's relative links (images included), outside code."""
    text = prose(page.read_text(encoding="utf-8"))
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in LINK.finditer(text)
            if not re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", m.group(1))]  # http:, https:, mailto: ...


def test_the_readme_is_a_front_page():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines, at most {README_MAX_LINES}"


def test_the_slugs_are_githubs():
    assert slug("Watching episodes: rerun and figures") == "watching-episodes-rerun-and-figures"
    assert slug("`experiments/paper.yaml` within a day on 2 cores: not met") == (
        "experimentspaperyaml-within-a-day-on-2-cores-not-met")
    assert slug("Beside learners nobody in this project wrote: TorchRL's MAPPO and MASAC (issue 15)") == (
        "beside-learners-nobody-in-this-project-wrote-torchrls-mappo-and-masac-issue-15")


def test_every_page_under_docs_is_reachable_from_the_readme():
    reached, todo = {README.resolve()}, [README]
    while todo:
        page = todo.pop()
        for _, target in links(page):
            path = (page.parent / target.split("#")[0]).resolve() if not target.startswith("#") else page
            if path.suffix == ".md" and path.is_file() and path not in reached:
                reached.add(path)
                todo.append(path)
    missing = [name(p) for p in (ROOT / "docs").glob("*.md") if p.resolve() not in reached and p.name not in APPENDED]
    assert not missing, f"pages no link from README.md leads to: {missing}"


@pytest.mark.parametrize("page", LINKED, ids=name)
def test_every_relative_link_resolves(page):
    broken = []
    for number, target in links(page):
        file, _, anchor = target.partition("#")
        path = (page.parent / file).resolve() if file else page
        if not path.exists():
            broken.append(f"{name(page)}:{number}: {target}: no such file")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(f"{name(page)}:{number}: {target}: no heading #{anchor} in {path.name}")
    assert not broken, "\n".join(broken)


def test_the_readme_numbers_script_names_sections_that_exist():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import readme_numbers
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    for key, (page, heading, _, _) in readme_numbers.QUOTED.items():
        assert (ROOT / page).is_file(), f"{key}: {page}"
        assert slug(heading) in anchors(ROOT / page), f"{key}: no heading {heading!r} in {page}"
