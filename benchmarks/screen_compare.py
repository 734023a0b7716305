"""Two or more configurations compared over their training seeds, by the evaluation protocol's
rule (docs/MODEL.md, "A above B"), as the screens choose SAC-CVAE's defaults. Each training seed
counts once, with its mean over the evaluation episodes as its value; the first configuration is
compared with each of the others.

    python benchmarks/screen_compare.py SCENARIO STEPS FOLDER[:METHOD] FOLDER[:METHOD] ...
        [--at validation|closing] [--metric total_reward]

A FOLDER is a results folder or a committed record (`experiments/records/NAME`); METHOD is the
report's name for one configuration in it (`SAC-CVAE`, `SAC`, `SAC-CVAE (paper preset)`), needed
where the folder holds several at SCENARIO and STEPS. `--at validation` (the default) reads each
run's last periodic evaluation (validation seeds 2000-2009, in its metrics.jsonl): screens and the
claims runs share those episodes. `--at closing` reads each run's closing evaluation, refused
where the configurations were evaluated on different seeds (a screen's 3000-3009 against the
claims runs' test seeds).
"""

import argparse
import sys

import numpy as np

from marjam.analysis.results import ReportError, load_results
from marjam.evaluation import why_not_above


def seed_values(folder, scenario, steps, method, at, metric):
    """{training seed: value} of one configuration in `folder`, with the episodes' first seed (the
    closing evaluation's, or the validation curve's 2000) and the configuration's name."""
    runs = [r for r in load_results(folder) if r.run.scenario == scenario and r.run.steps == steps]
    methods = sorted({r.method for r in runs})
    if method is None and len(methods) == 1:
        method = methods[0]
    chosen = [r for r in runs if r.method == method]
    if not chosen:
        found = ", ".join(methods) or "none"
        raise ReportError(f"{folder}: no finished {scenario} runs of {method or 'one method'} at {steps:,} env "
                          f"steps (methods there: {found}); name one as {folder}:METHOD")
    if at == "closing":
        first_seeds = {r.eval["seed"] for r in chosen}
        return {r.run.seed: r.value(metric) for r in chosen}, first_seeds, method
    values = {}
    for r in chosen:
        if not r.curve:
            raise ReportError(f"{r.folder}: no periodic evaluation in metrics.jsonl; compare --at closing")
        values[r.run.seed] = float(r.curve[-1]["eval"][metric]["mean"])
    return values, {2000}, method


def summary(values, metric):
    """The `why_not_above` form of per-seed values: their mean and std (ddof 1) over seeds."""
    array = np.array(list(values.values()))
    std = float(array.std(ddof=1)) if len(array) > 1 else 0.0
    return {"episodes": len(array), "metrics": {metric: {"mean": float(array.mean()), "std": std}}}


def verdict(a, b, metric):
    """"above", "below" (B above A) or "level", with which part of the rule the lead fails."""
    if not why_not_above(a, b, metric):
        return "above"
    if not why_not_above(b, a, metric):
        return "below"
    lead = a["metrics"][metric]["mean"] - b["metrics"][metric]["mean"]
    if lead == 0:
        return "level (equal means)"
    leader, (first, second) = ("its", (a, b)) if lead > 0 else ("the other's", (b, a))
    return f"level ({leader} lead is {why_not_above(first, second, metric)})"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="the scenario's name, as in the run folders (approach, retreat, ...)")
    parser.add_argument("steps", type=int, help="the runs' budget in env steps")
    parser.add_argument("sides", nargs="+", metavar="FOLDER[:METHOD]", help="two or more configurations")
    parser.add_argument("--at", choices=("validation", "closing"), default="validation",
                        help="the last validation evaluation (default) or the closing evaluation")
    parser.add_argument("--metric", default="total_reward", help="the metric compared (default total_reward)")
    args = parser.parse_args(argv)
    if len(args.sides) < 2:
        parser.error("give at least two configurations to compare")
    sides = []
    try:
        for side in args.sides:
            folder, _, method = side.partition(":")
            values, first_seeds, name = seed_values(folder, args.scenario, args.steps, method or None,
                                                    args.at, args.metric)
            sides.append((f"{name}, {folder.rstrip('/').split('/')[-1]}", values, first_seeds))
    except ReportError as exc:
        sys.exit(f"error: {exc}")
    episode_seeds = set().union(*(first for _, _, first in sides))
    if len(episode_seeds) > 1:
        sys.exit(f"error: the closing evaluations start at different seeds ({', '.join(map(str, sorted(episode_seeds)))}): "
                 "they played different episodes; compare --at validation")
    at = ("last validation evaluation (seeds 2000-2009)" if args.at == "validation"
          else f"closing evaluation (seeds from {episode_seeds.pop()})")
    print(f"{args.scenario}, {args.steps:,} env steps: {args.metric}, mean of each run's {at}\n")
    seeds = sorted(set().union(*(values for _, values, _ in sides)))
    print("| seed | " + " | ".join(label for label, _, _ in sides) + " |")
    print("|---|" + "---:|" * len(sides))
    for seed in seeds:
        cells = [f"{values[seed]:.1f}" if seed in values else "not finished" for _, values, _ in sides]
        print(f"| {seed} | " + " | ".join(cells) + " |")
    summaries = [summary(values, args.metric) for _, values, _ in sides]
    print("| mean ± std over seeds | " + " | ".join(
        f"{s['metrics'][args.metric]['mean']:.1f} ± {s['metrics'][args.metric]['std']:.1f} ({s['episodes']} seeds)"
        for s in summaries) + " |\n")
    first_label, first = sides[0][0], summaries[0]
    for (label, _, _), other in zip(sides[1:], summaries[1:]):
        share = first["metrics"][args.metric]["mean"] / other["metrics"][args.metric]["mean"]
        print(f"- {first_label} against {label}: {verdict(first, other, args.metric)}; "
              f"{100 * share:.1f}% of its mean")


if __name__ == "__main__":
    main()
