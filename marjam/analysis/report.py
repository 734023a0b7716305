"""`marjam report`: an experiment's finished runs aggregated into tables and figures.

Each finished run folder (one with ``run.json``, `marjam.experiments`) gives one value per
metric: the mean over its evaluation episodes.  Runs that differ only in their seed form a
group; a group's row is the mean over its seeds with a 95% confidence interval from
Student's t (``t(0.975, n - 1) * s / sqrt(n)``, s the sample standard deviation; none for a
single seed).  ``RESULTS/report/`` receives:

- ``summary.csv`` and ``summary.md``: one row per scenario, method, reward weights and budget;
- ``claims.csv`` and ``claims.md``: the source paper's claims checked (`marjam.analysis.claims`);
- ``pareto.csv`` and ``pareto.md``: each algorithm's Pareto front of total secrecy rate against
  total energy over the weights it was run with, and its hypervolume (`marjam.analysis.pareto`);
- ``upper_bound.csv`` and ``upper_bound.md`` when runs carry an offline upper bound
  (`marjam.analysis.upper_bound`): each method's gap to it and its percentage of it; the bounds
  themselves are kept in ``report/upper_bounds/``, one file per episode and scenario content, so
  that a later report (or another method's run of the same episode) reuses them;
- one PNG per figure of `marjam.analysis.figures` that the runs have data for;
- ``RESULTS.md``: all of the above as one page, opening with the training budget, the seeds and
  how many claims the runs decide, each figure with a caption saying what it shows and what is
  missing from it, and the figures not drawn with why.

Every file of a run folder the report reads (``run.json``, ``eval.json``, ``metrics.jsonl``,
``upper_bound.json``) is checked before anything is written: its checksum (`marjam.files`; files
written before checksums are read with an `UncheckedFile` warning) and the shape the report
reads; a bad one is refused (`BadFile`, exit 2) naming the file and the key.  Runs are identified
by their recorded configuration, not their folder's name: a folder recording the same run as
another (a copy) is counted once, and the report says which.

`marjam report` prints `summary_lines`: the runs read, the copies counted once, each scenario's
best method at its default point and its floors, the claims counted, and the files written.
"""

import csv
import io
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from ..errors import InvalidInput
from ..evaluation import METRICS
from ..files import MAX_NOTES_BYTES, atomic_write, read_text, write_json
from ..runs.lock import folder_lock
from ..runs.methods import FLOORS
from ..tables import table
from .results import (
    BOUND_SOLVER_VERSION,
    TABLE_METRICS,
    UPPER_BOUND_FILE,
    best_over_starts,
    default_point,
    default_weights,
    groups,
    load_results,
    mean_ci95,
    scenarios_of,
)

REPORT_DIR = "report"
BOUND_CACHE_DIR = "upper_bounds"
"""Under ``report/``: the offline upper bounds by episode key (`marjam.analysis.upper_bound`)."""
SUMMARY_WIDTH = 118
"""The widest line `summary_lines` prints."""


def summary_rows(results):
    """One dict per group: scenario, method, w_secrecy, w_energy, steps, seeds, and for every
    TABLE_METRICS name ``<name>_mean`` and ``<name>_ci95``."""
    rows = []
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        alike = not steps and all(m.eval["metrics"] == members[0].eval["metrics"] for m in members)
        row = {"scenario": scenario, "method": method, "w_secrecy": w1, "w_energy": w2, "steps": steps,
               "seeds": len(members), "alike": alike, "train_s_mean": float(np.mean([m.train_s for m in members]))}
        for metric in TABLE_METRICS:
            row[f"{metric}_mean"], row[f"{metric}_ci95"] = (_over_episodes(members[0], metric) if alike else
                                                            mean_ci95([m.value(metric) for m in members]))
        rows.append(row)
    return rows


def _over_episodes(result, metric):
    """(mean, half-width of the 95% t interval) over one run's evaluation episodes: a planner's
    runs that are alike (deterministic on the same test episodes) are one run, spread over episodes."""
    summary, episodes = result.eval["metrics"][metric], result.eval["episodes"]
    if episodes < 2:
        return summary["mean"], math.nan
    return summary["mean"], float(stats.t.ppf(0.975, episodes - 1) * summary["std"] / math.sqrt(episodes))


def _cell(mean, half, digits):
    if math.isnan(half):
        return f"{mean:,.{digits}f}"
    return f"{mean:,.{digits}f} ± {half:,.{digits}f}"


def write_csv(rows, path):
    """`rows` (dicts, the first's keys the columns) as a CSV file, NaN as an empty cell."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})
    atomic_write(path, text.getvalue())
    return path


def summary_markdown(rows):
    digits = {"total_energy_j": 0, "rate_violations": 1, "interference_violations": 1}
    header = ["scenario", "method", "w1 / w2", "budget (env steps)", "seeds"]
    for metric in TABLE_METRICS:
        label, unit = METRICS[metric]
        header.append(f"{label} ({unit})" if unit else label)
    lines = []
    for row in rows:
        seeds = (f"1 run ({row['seeds']} alike)" if row["seeds"] > 1 else "1 run") if row.get("alike") else row["seeds"]
        line = [row["scenario"], row["method"], f"{row['w_secrecy']:g} / {row['w_energy']:g}",
                f"{row['steps']:,}" if row["steps"] else "not trained", seeds]
        line += [_cell(row[f"{m}_mean"], row[f"{m}_ci95"], digits.get(m, 1)) for m in TABLE_METRICS]
        line.append(f"{row['train_s_mean'] / 60:,.1f}" if row["steps"] else "not trained")
        lines.append(line)
    header.append("training, mean per run (min)")
    return ("Mean over seeds ± the 95% confidence interval (Student's t); each seed's value is its mean over "
            "the evaluation episodes.  A planner whose runs are alike (\"1 run\": deterministic on the same "
            "test episodes, whatever its seed) is one run, ± its interval over those episodes.  A run's training time is its wall-clock from the start of training "
            "to its final evaluation (one torch thread; the predictor's fitting and the periodic evaluations "
            "included).\n\n" + table(header, lines, "markdown"))


def pareto_rows(results):
    """Per scenario and trained-with-jamming method run at two or more weightings at one budget:
    its Pareto front (secrecy up, energy down) over the weightings' seed means at that budget (the
    one with the most weightings, the largest of those: a front never joins budgets, as Fig. 10
    does not), and the hypervolume against a reference point shared by every method of the scenario."""
    from .pareto import hypervolume, pareto_front, reference_point

    points = {}
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        secrecy = float(np.mean([m.value("total_secrecy_rate") for m in members]))
        energy = float(np.mean([m.value("total_energy_j") for m in members]))
        points.setdefault(scenario, {}).setdefault(method, {}).setdefault(steps, {})[(w1, w2)] = (secrecy, energy)
    rows = []
    for scenario, methods in points.items():
        swept = {}
        for method, budgets in methods.items():
            steps = max(budgets, key=lambda b: (len(budgets[b]), b))
            if len(budgets[steps]) >= 2:
                swept[method] = steps, budgets[steps]
        if not swept:
            continue
        everything = np.array([xy for _, p in swept.values() for xy in p.values()])
        reference = reference_point(everything)
        for method, (steps, by_weight) in swept.items():
            xy = np.array(list(by_weight.values()))
            front = pareto_front(xy)
            rows.append({"scenario": scenario, "method": method, "steps": steps, "weightings": len(xy),
                         "front": [{"w_secrecy": w[0], "total_secrecy_rate": float(s), "total_energy_j": float(e)}
                                   for w, (s, e) in by_weight.items() if any(np.all(f == (s, e)) for f in front)],
                         "hypervolume": hypervolume(xy, reference),
                         "reference_secrecy": float(reference[0]), "reference_energy_j": float(reference[1])})
    return rows


def upper_bound_rows(results):
    """Per group whose runs carry an upper bound: the policy's deterministic total reward, the
    bound's, the gap, and the policy's share of the bound (percent, each run's own ratio),
    means with 95% intervals over seeds."""
    rows = []
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        bounded = [m for m in members if best_over_starts(m.upper_bound)]
        if not bounded:
            continue
        row = {"scenario": scenario, "method": method, "w_secrecy": w1, "steps": steps, "seeds": len(bounded)}
        for key, values in (("policy_reward", [m.upper_bound["start"]["total_reward"] for m in bounded]),
                            ("bound_reward", [m.upper_bound["total_reward"] for m in bounded]),
                            ("gap", [m.upper_bound["gap"] for m in bounded]),
                            ("percent_of_bound", [100.0 * m.upper_bound["start"]["total_reward"]
                                                  / m.upper_bound["total_reward"]
                                                  if m.upper_bound["total_reward"] > 0 else math.nan
                                                  for m in bounded])):
            row[f"{key}_mean"], row[f"{key}_ci95"] = mean_ci95(values)
        rows.append(row)
    return rows


def bound_runs(todo, max_iterations=None, cache=None):
    """Compute the offline upper bound of the first evaluation episode of each run of `todo`
    (``[(folder, run)]``, runs of one scenario content), all in one batch of
    `marjam.analysis.upper_bound.upper_bounds` (at most `max_iterations` optimiser iterations,
    default its own; bounds kept in the `cache` folder), and write each ``folder/upper_bound.json``;
    returns their dicts, in order."""
    import torch

    from ..episodes import load_episodes
    from ..experiments import run_scenario
    from .upper_bound import DEFAULT_MAX_ITERATIONS, upper_bounds

    torch.set_num_threads(1)
    episodes = [load_episodes(Path(folder) / "episodes")[0] for folder, _ in todo]
    max_iterations = max_iterations or DEFAULT_MAX_ITERATIONS
    bounds = upper_bounds(run_scenario(todo[0][1]), episodes, max_iterations, cache=cache)
    out = []
    for (folder, _), episode, bound in zip(todo, episodes, bounds):
        record = bound.to_dict() | {"episode_seed": episode.seed, "max_iterations": max_iterations,
                                    "solver_version": BOUND_SOLVER_VERSION}
        write_json(Path(folder) / UPPER_BOUND_FILE, record)  # checksummed, atomic
        out.append(record)
    return out


def runs_to_bound(results):
    """The runs the report bounds: each scenario's default point with jamming on (every method
    compared in Figs. 4-5, each at its largest budget), the predictor's ablations there (SAC +
    LSTM, SAC-CVAE without it) and the variants of other settings (layer-normalised critics, say),
    those with stored episodes, each once."""
    chosen = {}
    for scenario in scenarios_of(results):
        for predictor in (None, True, False):
            chosen.update((r.folder, r) for r in default_point(results, scenario, True, predictor, variants=True)
                          if (r.folder / "episodes").is_dir())
    return list(chosen.values())


def compute_upper_bounds(results, workers=None, progress=True, max_iterations=None, cache=None):
    """Bound every run of `runs_to_bound` whose ``upper_bound.json`` is missing or from an older
    solver: one batch per scenario content, `workers` batches at a time on a process pool
    (default one per CPU), bounds kept in the `cache` folder.  Then every run of one episode
    (`marjam.analysis.upper_bound.episode_key`) is measured against the highest bound any of them
    reached, so that no method's number depends on whose trajectory found it.  The results gain
    their `upper_bound`."""
    import os
    import sys
    from concurrent.futures import as_completed

    from tqdm import tqdm

    from ..experiments import run_scenario
    from ..experiments.pools import process_pool  # workers that die with this process
    from ..files import content_digest

    chosen = runs_to_bound(results)
    batches = {}
    for r in chosen:
        if not best_over_starts(r.upper_bound):
            batches.setdefault(content_digest(run_scenario(r.run).to_dict()), []).append(r)
    if batches:
        workers = max(1, min(workers or os.cpu_count() or 1, len(batches)))
        with process_pool(workers) as pool:
            futures = {pool.submit(bound_runs, [(r.folder, r.run) for r in batch], max_iterations, cache): batch
                       for batch in batches.values()}
            with tqdm(total=sum(map(len, batches.values())), desc="upper bounds", unit="run", disable=not progress,
                      file=sys.stderr) as bar:
                for future in as_completed(futures):
                    for r, bound in zip(futures[future], future.result()):
                        r.upper_bound = bound
                    bar.update(len(futures[future]))
    _share_the_best_bound([r for r in chosen if best_over_starts(r.upper_bound)], max_iterations)


def _share_the_best_bound(runs, max_iterations=None):
    """Runs whose episodes share a key take the highest bound among them (rewriting their files).
    Each key is the episode's `episode_key` as computed now, so that a bound kept under an older
    form of the key (before `KEY_RESOLUTION_M`) joins its episode's group; a record without its
    ``max_iterations`` was made at `max_iterations` (default the solver's)."""
    from ..episodes import load_episodes
    from ..experiments import run_scenario
    from .upper_bound import DEFAULT_MAX_ITERATIONS, episode_key

    best = {}
    for r in runs:
        limit = r.upper_bound.get("max_iterations", max_iterations or DEFAULT_MAX_ITERATIONS)
        key = episode_key(run_scenario(r.run), load_episodes(r.folder / "episodes")[0], limit)
        if key != r.upper_bound["key"]:
            r.upper_bound = {**r.upper_bound, "key": key}
            write_json(r.folder / UPPER_BOUND_FILE, r.upper_bound)
        if key not in best or r.upper_bound["total_reward"] > best[key]["total_reward"]:
            best[key] = r.upper_bound
    for r in runs:
        top = best[r.upper_bound["key"]]
        if top["total_reward"] > r.upper_bound["total_reward"]:
            own = r.upper_bound["start"]
            r.upper_bound = {**top, "start": own, "gap": top["total_reward"] - own["total_reward"],
                             "improved": top["total_reward"] > own["total_reward"]}
            write_json(r.folder / UPPER_BOUND_FILE, r.upper_bound)


def _write_table(out, name, rows, markdown, written):
    written[f"{name}.csv"] = write_csv(rows, out / f"{name}.csv")
    atomic_write(out / f"{name}.md", markdown)
    written[f"{name}.md"] = out / f"{name}.md"


@dataclass
class Report:
    """What `build_report` read and wrote."""

    results_dirs: list
    """The results folders read, in order."""
    out: Path
    """The folder written into: ``report`` in the first of them."""
    results: list
    rows: list
    """`summary_rows`."""
    claims: list
    """`marjam.analysis.claims.check_claims`."""
    written: dict
    """{what: path} of every file written."""
    skipped: dict
    """{figure: why not drawn}."""
    captions: dict = field(default_factory=dict)
    """{figure file name: caption}."""
    page: Path | None = None
    copies: dict = field(default_factory=dict)
    """{run folder: the folder it is a copy of}: the copied runs `load_results` counted once."""


def write_report(results_dir, upper_bounds=True, workers=None, progress=True, page=None, bound_iterations=None,
                 notes=None):
    """Write the tables, figures and a results page (``RESULTS.md``) into ``results_dir/report/``
    (`results_dir` several folders, a list: read as one, written into the first's),
    first computing the offline upper bounds the runs lack (unless not `upper_bounds`); with
    `page` a path, the page is also written there, its figures copied into a folder beside it
    named after it (``docs/RESULTS.md``: ``docs/results/``); `notes`, a Markdown file, ends the page.  Returns {what: path} of every
    file written and {figure: why not} of every figure the runs had no data for."""
    report = build_report(results_dir, upper_bounds, workers, progress, page, bound_iterations, notes)
    return report.written, report.skipped


def build_report(results_dir, upper_bounds=True, workers=None, progress=True, page=None, bound_iterations=None,
                 notes=None):
    """`write_report`, returning the whole `Report`."""
    from . import figures as report_figures
    from .claims import check_claims, claims_markdown
    from .convergence import convergence_markdown, convergence_rows

    notes = read_text(notes, "notes file", MAX_NOTES_BYTES, error=InvalidInput) if notes is not None else ""  # before any work
    copies = {}
    results = load_results(results_dir, copies)
    results_dir = [Path(d) for d in (results_dir if isinstance(results_dir, (list, tuple)) else [results_dir])]
    out = results_dir[0] / REPORT_DIR
    if upper_bounds:
        compute_upper_bounds(results, workers, progress, bound_iterations, cache=out / BOUND_CACHE_DIR)
    out.mkdir(exist_ok=True)
    with folder_lock(out, "the report folder"):  # one `marjam report` at a time writes it
        written, sections = {}, {}
        rows = summary_rows(results)
        sections["Summary"] = summary_markdown(rows)
        _write_table(out, "summary", rows, sections["Summary"], written)
        claims = check_claims(results)
        if claims:
            sections["The paper's claims"] = claims_markdown(claims)
            _write_table(out, "claims", claims, sections["The paper's claims"], written)
        convergence = convergence_rows(results)
        if convergence:
            sections["Have the curves flattened?"] = convergence_markdown(convergence)
            _write_table(out, "convergence", convergence, sections["Have the curves flattened?"], written)
        pareto = pareto_rows(results)
        if pareto:
            flat = [{k: v for k, v in row.items() if k != "front"} | {"front_points": len(row["front"])} for row in pareto]
            sections["Pareto fronts"] = pareto_markdown(pareto)
            _write_table(out, "pareto", flat, sections["Pareto fronts"], written)
        bounds = upper_bound_rows(results)
        if bounds:
            sections["Gap to the offline upper bound"] = upper_bound_markdown(bounds)
            _write_table(out, "upper_bound", bounds, sections["Gap to the offline upper bound"], written)
        figures, skipped, captions = report_figures.draw_all(results, out, pareto_rows=pareto, progress=progress)
        written.update(figures)
        written["RESULTS.md"] = out / "RESULTS.md"
        atomic_write(written["RESULTS.md"], results_page(results, sections, figures, "", notes, captions, skipped, claims))
        if page is not None:
            page = Path(page)
            figure_dir = page.parent / page.stem.lower()
            figure_dir.mkdir(parents=True, exist_ok=True)
            for name, path in figures.items():
                atomic_write(figure_dir / name, Path(path).read_bytes())
            atomic_write(page, results_page(results, sections, figures, f"{figure_dir.name}/", notes, captions, skipped,
                                            claims))
            written[str(page)] = page
        return Report(results_dir, out, results, rows, claims, written, skipped, captions, page, copies)


def _seed_list(seeds):
    seeds = sorted(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def _budgets(results):
    return sorted({r.run.steps for r in results if r.run.trained})


def _budget_text(budgets):
    if not budgets:
        return "no trained runs"
    if len(budgets) == 1:
        return f"{budgets[0]:,} env steps per trained run"
    return f"{', '.join(f'{b:,}' for b in budgets[:-1])} or {budgets[-1]:,} env steps per trained run"


def page_head(results, claims=()):
    """The results page's opening: what was run, then the training budget, the seeds per group and
    the claims decided, with a warning where the budget or the seeds decide nothing."""
    from .claims import MIN_DECIDING_BUDGET, MIN_SEEDS, claim_counts

    budgets = _budgets(results)
    episodes = sorted({r.eval["episodes"] for r in results})
    hours = sum(r.train_s for r in results) / 3600
    counts = {key: len({m.run.seed for m in members}) for key, members in groups(results).items()}
    most = max(counts.values())
    fewer = [f"{s} {m}" + ("" if (w1, w2) == default_weights(results, s) else f" (w1 {w1:g})")
             + (f" at {steps:,} env steps" if steps and len(budgets) > 1 else "") + f" ({n})"
             for (s, m, w1, w2, steps), n in counts.items() if n < most]
    lines = [f"# Results\n\n*Generated by `marjam report` from {len(results)} finished runs: "
             f"{', '.join(scenarios_of(results))}; {', '.join(map(str, episodes))} evaluation episodes per run "
             f"(test seeds 1000 on); {hours:.1f} hours of training and evaluation in all.*\n"]
    lines.append(f"- **Training budget:** {_budget_text(budgets)} (the planners are not trained).")
    seeds = f"{_seed_list({r.run.seed for r in results})}: {most} per group"
    if fewer:
        seeds += (f"; fewer in {len(fewer)}: " + ", ".join(fewer[:6])
                  + (f" and {len(fewer) - 6} more" if len(fewer) > 6 else ""))
    lines.append(f"- **Seeds:** {seeds}.")
    if claims:
        held, not_held, undecided = claim_counts(claims)
        lines.append(f"- **The paper's claims:** {held} hold, {not_held} do not, {undecided} not decided. A claim is "
                     f"decided only where every group it compares has at least {MIN_SEEDS} seeds "
                     f"(`marjam.analysis.claims.MIN_SEEDS`) and at least {MIN_DECIDING_BUDGET:,} env steps of training "
                     "(`MIN_DECIDING_BUDGET`).")
    short = bool(budgets) and max(budgets) < MIN_DECIDING_BUDGET
    if short or most < MIN_SEEDS:
        why = ([f"every run trained for less than {MIN_DECIDING_BUDGET:,} env steps"] if short else []) + \
              ([f"no group has {MIN_SEEDS} seeds"] if most < MIN_SEEDS else [])
        lines.append(f"\n**These runs decide none of the paper's claims** ({'; '.join(why)}): they show that the "
                     "pipeline runs, not how the methods compare.")
    return "\n".join(lines) + "\n"


def results_page(results, sections, figures, figure_prefix, notes="", captions=None, skipped=None, claims=()):
    """The report as one Markdown page: what was run (`page_head`), the tables, every figure with its
    caption (`captions`, {file name: text}) and the figures not drawn with why (`skipped`), then
    `notes` (Markdown a person wrote about these results, kept across regenerations)."""
    from .figures import CAPTIONS, PER_SCENARIO, caption

    captions = captions or {}
    body = [f"## {title}\n\n{text}" for title, text in sections.items()]
    body.append("## Figures\n")
    for name in figures:
        title = next((c for prefix, c in CAPTIONS.items() if name.startswith(prefix)), name)
        prefix = next((p for p in PER_SCENARIO if name.startswith(p)), None)
        if prefix:  # <prefix>_<what>_<scenario>.png, the scenario's name its own underscores and all
            title += f", {name[len(prefix) + 1:-len('.png')].split('_', 1)[1]}"
        text = captions.get(name) or caption(name)
        body.append(f"### {title}\n\n![{title}]({figure_prefix}{name})\n\n*{text}*\n")
    if skipped:
        body.append("### Figures not drawn\n\n" + "".join(
            f"- {CAPTIONS.get(name, name)}: {why}.\n" for name, why in skipped.items()))
    return "\n".join([page_head(results, claims), *body, notes])


def summary_lines(report):
    """What `marjam report` prints: the runs read; per scenario its default point's best method by
    mean total reward and its floors; the claims counted; the files written.  No line is wider
    than SUMMARY_WIDTH (bar a path longer than that); every number has its unit."""
    from .claims import MIN_DECIDING_BUDGET, MIN_SEEDS, claim_counts

    results = report.results
    scenarios = len(scenarios_of(results))
    lines = [f"read {len(results)} finished run{'s' if len(results) > 1 else ''} under {', '.join(map(str, report.results_dirs))}: "
             f"{scenarios} scenario{'s' if scenarios > 1 else ''}, {_budget_text(_budgets(results))}, "
             f"seeds {_seed_list({r.run.seed for r in results})}"]
    if report.copies:
        named = [f"{Path(c).name} (of {Path(k).name})" for c, k in report.copies.items()]
        lines.append(f"counted once: {len(named)} run folder{'s' if len(named) > 1 else ''} recording the same "
                     "run as another (copies): " + ", ".join(named[:3])
                     + (f" and {len(named) - 3} more (each on stderr)" if len(named) > 3 else ""))
    lines.append("best method at each scenario's default point by mean total reward (no unit, higher is better), "
                 "then its floors:")
    for scenario in scenarios_of(results):
        point = groups(default_point(results, scenario, True))
        if not point:
            lines.append(f"  {scenario}: no runs with jamming on")
            continue
        mean = {key: float(np.mean([m.value("total_reward") for m in members])) for key, members in point.items()}
        best = max(mean, key=mean.get)
        members = point[best]
        text = (f"  {scenario} (w1 {best[2]:g} / w2 {best[3]:g}): {best[1]} {mean[best]:,.1f} "
                f"({np.mean([m.value('total_secrecy_rate') for m in members]):,.1f} bit/s/Hz, "
                f"{np.mean([m.value('total_energy_j') for m in members]):,.0f} J, {len(members)} "
                f"seed{'s' if len(members) > 1 else ''}); ")
        floors = [f"{key[1]} {mean[key]:,.1f}" for key, runs in point.items() if runs[0].run.algo in FLOORS]
        lines.append(text + ("floors " + ", ".join(floors) if floors else "no floors run"))
    if report.claims:
        held, not_held, undecided = claim_counts(report.claims)
        lines.append(f"the paper's claims: {held} hold, {not_held} do not, {undecided} not decided "
                     f"(under {MIN_SEEDS} seeds or {MIN_DECIDING_BUDGET:,} env steps of training)")
    files = [name for name, path in report.written.items() if Path(path).parent == report.out]
    tables = [n for n in files if n.endswith((".csv", ".md")) and n != "RESULTS.md"]
    pngs = [n for n in files if n.endswith(".png")]
    lines.append(f"wrote {len(files)} files into {report.out}:")
    lines.append(f"  the results page: {report.out / 'RESULTS.md'}")
    lines.append("  tables: " + ", ".join(tables))
    lines.append(f"  {len(pngs)} figures (PNG, captioned in RESULTS.md): " + ", ".join(pngs))
    if report.skipped:
        lines.append("  not drawn for want of data (why: RESULTS.md, 'Figures not drawn'): "
                     + ", ".join(report.skipped))
    if report.page is not None:
        lines.append(f"also the page {report.page}, its figures in {report.page.parent / report.page.stem.lower()}")
    out = []
    for line in lines:
        indent = " " * (len(line) - len(line.lstrip()))
        out += textwrap.wrap(line, SUMMARY_WIDTH, subsequent_indent=indent + "  ", break_on_hyphens=False,
                             break_long_words=False) or [""]
    return out


def pareto_markdown(rows):
    lines = [[r["scenario"], r["method"], f"{r['steps']:,}" if r["steps"] else "not trained", r["weightings"],
              ", ".join(f"w1 {p['w_secrecy']:g}: {p['total_secrecy_rate']:.1f} bit/s/Hz at {p['total_energy_j']:,.0f} J"
                        for p in r["front"]),
              f"{r['hypervolume']:,.1f}"] for r in rows]
    reference = {r["scenario"]: (r["reference_secrecy"], r["reference_energy_j"]) for r in rows}
    note = "; ".join(f"{s}: ({x:.1f} bit/s/Hz, {y:,.0f} J)" for s, (x, y) in reference.items())
    return (f"Hypervolume in (bit/s/Hz) x J, dominated by the front and bounded by the reference point ({note}).\n\n"
            + table(["scenario", "method", "budget (env steps)", "weightings", "Pareto front", "hypervolume"], lines,
                    "markdown"))


def upper_bound_markdown(rows):
    lines = [[r["scenario"], r["method"], f"{r['w_secrecy']:g}", f"{r['steps']:,}" if r["steps"] else "not trained",
              r["seeds"], _cell(r["policy_reward_mean"], r["policy_reward_ci95"], 1),
              _cell(r["bound_reward_mean"], r["bound_reward_ci95"], 1), _cell(r["gap_mean"], r["gap_ci95"], 1),
              _cell(r["percent_of_bound_mean"], r["percent_of_bound_ci95"], 1)]
             for r in rows]
    return ("Total reward of the first evaluation episode (seed 1000) with fading off and the Eve and vessel tracks "
            "known (`marjam.analysis.upper_bound`): the policy's own trajectory under that model, the bound (the "
            "best optimum over warm starts from the heuristic's, greedy's, hover's, random policies' and every "
            "method's own trajectories, so that every method of a scenario is measured against one number), the "
            "gap, and the policy's total as a percentage of the bound.\n\n"
            + table(["scenario", "method", "w1", "budget (env steps)", "seeds", "policy", "upper bound", "gap",
                     "% of bound"], lines, "markdown"))
