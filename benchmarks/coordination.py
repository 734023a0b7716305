"""Learners against the heuristic on one scenario, by the evaluation protocol's rule over seeds,
with each group's share of the offline upper bound (benchmarks/README.md, "Learners that coordinate").

    python experiments/records.py restore claims && python experiments/records.py restore coordination
    python experiments/records.py restore coordination-normalised
    python benchmarks/coordination.py results/claims results/coordination results/coordination-normalised

Reads the finished runs of the folders given (as `marjam report` does: a run two folders hold is
counted once) and prints, for every trained method at every budget on `--scenario` (default
extended), its total reward on the test seeds (mean over seeds, 95% interval), whether it is above
the heuristic by docs/MODEL.md's rule ("A above B", over the seeds' means, as the claims read it),
and its policy's share of the bound on the first test episode where `marjam report` computed one.
"""

import argparse
import math

from marjam.analysis.claims import seed_summary
from marjam.analysis.results import best_over_starts, groups, load_results, mean_ci95
from marjam.evaluation import why_not_above

METRIC = "total_reward"


def rows(results, scenario):
    """[(method, budget, seeds, (mean, ci95), verdict against the heuristic, (% of bound mean, ci95) or None)]."""
    grouped = {key: members for key, members in groups(results).items() if key[0] == scenario}
    heuristic = next((members for (_, method, *_), members in grouped.items() if method == "Heuristic"), None)
    if heuristic is None:
        raise SystemExit(f"no heuristic run on {scenario} in the folders given")
    out = []
    for (_, method, _, _, steps), members in grouped.items():
        if not members[0].run.trained:
            continue
        why = why_not_above(seed_summary(members, METRIC), seed_summary(heuristic, METRIC), METRIC)
        bounded = [m for m in members if best_over_starts(m.upper_bound)]
        share = mean_ci95([100.0 * m.upper_bound["start"]["total_reward"] / m.upper_bound["total_reward"]
                           for m in bounded]) if bounded else None
        out.append((method, steps, len(members), mean_ci95([m.value(METRIC) for m in members]),
                    "above" if not why else why, share))
    return out, mean_ci95([m.value(METRIC) for m in heuristic])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", help="results folders, read as one")
    parser.add_argument("--scenario", default="extended")
    args = parser.parse_args(argv)
    table, (h_mean, _) = rows(load_results(args.results), args.scenario)
    print(f"heuristic on {args.scenario}: {h_mean:.1f} total reward (10% above it: {1.1 * h_mean:.1f})\n")
    print("| method | budget (env steps) | seeds | total reward | against the heuristic (the rule) | % of bound |")
    print("|---|---|---|---|---|---|")

    def cell(value):
        mean, ci = value
        return f"{mean:.1f}" + ("" if math.isnan(ci) else f" ± {ci:.1f}")

    for method, steps, seeds, reward, verdict, share in sorted(table, key=lambda r: (r[1], r[3][0])):
        print(f"| {method} | {steps:,} | {seeds} | {cell(reward)} | {verdict} | "
              f"{'not computed' if share is None else cell(share)} |")


if __name__ == "__main__":
    main()
