"""The source paper's claims about its results, checked against an experiment's runs.

Each claim is tested at a scenario's default point (`marjam.analysis.results.default_point`: each
method at its own largest budget, which a claim's evidence names where they differ), over seeds:
a method's value is its mean over seeds, and "A above B" is the rule of docs/MODEL.md,
"Evaluation protocol", applied to the seed values (A's mean exceeds B's by more than 10% of
|B's mean| and by more than two standard errors of the difference).  The paper's claims (Section VI):

- with one Eve, SAC-CVAE's total secrecy rate is above that of SAC, DDPG, TD3, PPO and greedy;
- its total energy is near the best: here, within 10% of the lowest of the paper's methods
  (SAC-CVAE and `BASELINES`; the floors hover and random are not among them);
- as the paper words the energies: on approach "DDPG has a minimum total energy consumption"
  (Fig. 4), on retreat SAC-CVAE "outperforms other algorithms both in secrecy rate and energy
  consumption" (Fig. 5): the named method's mean total energy is the lowest of the paper's methods;
- "upon convergence, the SAC-CVAE algorithm achieves greater cumulative rewards compared to other
  comparison algorithms" (Figs. 6-7): each run's converged reward is the mean total reward of the
  last evaluation of its training curve (validation seeds), and SAC-CVAE's is above each learned
  baseline's by the rule above;
- the non-jamming approach's total secrecy (unclipped, as the paper plots it) is about 0: here,
  within 10% of the jamming SAC-CVAE's in magnitude; and jamming is above it;
- with several Eves, the non-jamming minimum total secrecy (unclipped) is negative, and
  jamming's is above it.

A claim is *decided* only where every group of runs it reads has at least `MIN_SEEDS` seeds and
every trained one at least `MIN_DECIDING_BUDGET` env steps of training; otherwise its row says
``decided`` False and why (``not_decided_because``), and the page shows "not decided (...)"
instead of yes / no.  ``holds`` is what the runs measure either way.
"""

import numpy as np

from ..evaluation import is_above
from ..tables import table
from ..runs.methods import METHODS, OURS, PAPER_METHODS
from .results import steps_note, default_point, scenarios_of

NEAR = 0.1
"""'Near the best' and 'about 0' both mean within this fraction."""
BASELINES = tuple(m for m in PAPER_METHODS if m != OURS)
"""The methods the paper compares SAC-CVAE with (`marjam.runs.methods`, ``paper=True``)."""
LEARNED_BASELINES = tuple(m for m in BASELINES if METHODS[m].trained)
"""The baselines with a convergence curve (Figs. 6-7)."""
LOWEST_ENERGY = {"approach": "ddpg", "retreat": "sac-cvae"}
"""The method the paper finds lowest in total energy, per Eve pattern (Figs. 4-5)."""
MIN_SEEDS = 3
"""The fewest seeds per compared group for a claim to be decided.  The "above" rule weighs a
gap against the standard error over seeds: with 2 seeds the standard deviation rests on one
degree of freedom (a 95% t quantile of 12.7, against 4.3 with 3 seeds), so one lucky or unlucky
seed decides the claim; 3 is the fewest that estimate the spread at all (the paper's 5 do
better)."""
MIN_DECIDING_BUDGET = 5_000
"""The fewest env steps of training per trained group for a claim to be decided.  The off-policy
learners act uniformly at random for their first 2,000 env steps (``learning_starts`` of
`marjam.learning.trainer`), and in the 10,000-step runs of docs/RESULTS.md every method's evaluation
reward stays on that random plateau until about 5,000 env steps before the methods separate
(Figs. 6-7): below it a comparison measures the initialisation, not the methods.  (The paper's
budget, as experiments/paper.yaml reads it, is 400,000.)"""


def _converged_reward(run):
    """The mean total reward of the last periodic evaluation of the run's training curve."""
    return float(run.curve[-1]["eval"]["total_reward"]["mean"])


def seed_summary(runs, metric, value=None):
    """The `evaluate`-shaped dict `is_above` reads, over seeds instead of episodes; `value` maps
    a run to its value (default: its evaluation's mean of `metric`)."""
    values = np.array([value(r) if value else r.value(metric) for r in runs])
    return {"episodes": len(values),
            "metrics": {metric: {"mean": float(values.mean()),
                                 "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0}}}


def _mean(runs, metric):
    return float(np.mean([r.value(metric) for r in runs]))


def decision(*compared):
    """(decided, why not) for a claim reading the groups of runs `compared`: decided when each has
    at least MIN_SEEDS seeds and each trained one at least MIN_DECIDING_BUDGET env steps; the
    reason ("" when decided) names the shortfall with its unit."""
    compared = [runs for runs in compared if runs]
    seeds = min((len({r.run.seed for r in runs}) for runs in compared), default=0)
    budgets = [r.run.steps for runs in compared for r in runs if r.run.trained]
    why = []
    if seeds < MIN_SEEDS:
        why.append(f"{seeds} seed{'' if seeds == 1 else 's'}, needs {MIN_SEEDS}")
    if budgets and min(budgets) < MIN_DECIDING_BUDGET:
        why.append(f"{min(budgets):,} env steps of training, needs {MIN_DECIDING_BUDGET:,}")
    return not why, "; ".join(why)


def _row(scenario, claim, holds, evidence, *compared):
    decided, why = decision(*compared)
    budgets = steps_note([r for runs in compared for r in runs])
    if budgets:
        evidence += f" ({budgets})"
    return {"scenario": scenario, "claim": claim, "holds": bool(holds), "evidence": evidence,
            "decided": decided, "not_decided_because": why}


def check_claims(results):
    """[{scenario, claim, holds (bool: what the runs measure), evidence (str with units), decided
    (bool, `decision`), not_decided_because (str)}] for every claim the runs can test."""
    rows = []
    for scenario in scenarios_of(results):
        jam, nojam = default_point(results, scenario, True), default_point(results, scenario, False)
        multi_eve = any(r.n_eves > 1 for r in jam + nojam)
        ours = [r for r in jam if r.run.algo == "sac-cvae"]
        ours_off = [r for r in nojam if r.run.algo == "sac-cvae"]
        if not multi_eve and ours:
            mine = seed_summary(ours, "total_secrecy_rate")
            for algo in BASELINES:
                theirs = [r for r in jam if r.run.algo == algo]
                if theirs:
                    holds = is_above(mine, seed_summary(theirs, "total_secrecy_rate"), "total_secrecy_rate")
                    rows.append(_row(scenario, f"SAC-CVAE above {theirs[0].method} in total secrecy", holds,
                                     f"{_mean(ours, 'total_secrecy_rate'):.1f} vs "
                                     f"{_mean(theirs, 'total_secrecy_rate'):.1f} bit/s/Hz", ours, theirs))
            energies = {}
            for r in jam:
                if r.run.algo in ("sac-cvae", *BASELINES):
                    energies.setdefault(r.method, []).append(r)
            best_method = min(energies, key=lambda m: _mean(energies[m], "total_energy_j"))
            best = _mean(energies[best_method], "total_energy_j")
            own = _mean(ours, "total_energy_j")
            rows.append(_row(scenario, "SAC-CVAE's total energy near the best (within 10%)", own <= (1 + NEAR) * best,
                             f"{own:,.0f} J vs {best:,.0f} J ({best_method})", ours, *energies.values()))
            lowest = _pattern_lowest_energy(jam, energies)
            if lowest is not None:
                label = lowest[0].method
                rows.append(_row(scenario, f"{label} lowest in total energy (the paper's Figs. 4-5)",
                                 label == best_method,
                                 f"{label}: {_mean(lowest, 'total_energy_j'):,.0f} J; lowest: {best_method}, "
                                 f"{best:,.0f} J", *energies.values()))
            rows += _convergence_claims(scenario, jam, ours)
        if ours and ours_off:
            metric_on = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate"
            metric_off = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate_unclipped"
            on, off = _mean(ours, metric_on), _mean(ours_off, metric_off)
            if multi_eve:
                rows.append(_row(scenario, "non-jamming min total secrecy (unclipped) negative", off < 0,
                                 f"{off:.1f} bit/s/Hz", ours_off))
            else:
                rows.append(_row(scenario, "non-jamming total secrecy (unclipped) about 0", abs(off) <= NEAR * abs(on),
                                 f"{off:.1f} bit/s/Hz (jamming: {on:.1f})", ours, ours_off))
            on_summary = seed_summary(ours, metric_on)
            off_summary = seed_summary(ours_off, metric_off)
            off_summary["metrics"][metric_on] = off_summary["metrics"].pop(metric_off)
            rows.append(_row(scenario, "jamming above non-jamming (SAC-CVAE)",
                             is_above(on_summary, off_summary, metric_on), f"{on:.1f} vs {off:.1f} bit/s/Hz",
                             ours, ours_off))
    return rows


def _pattern_lowest_energy(jam, energies):
    """The runs of the method the paper finds lowest in energy for this scenario's one Eve's
    pattern (`LOWEST_ENERGY`), or None."""
    from ..experiments import run_scenario

    algo = LOWEST_ENERGY.get(run_scenario(jam[0].run).eves[0].pattern)
    matches = [runs for runs in energies.values() if runs[0].run.algo == algo]
    return matches[0] if matches else None


def _convergence_claims(scenario, jam, ours):
    """SAC-CVAE's converged reward above each learned baseline's (Figs. 6-7)."""
    rows = []
    ours = [r for r in ours if r.curve]
    if not ours:
        return rows
    mine = seed_summary(ours, "total_reward", _converged_reward)
    for algo in LEARNED_BASELINES:
        theirs = [r for r in jam if r.run.algo == algo and r.curve]
        if theirs:
            rows.append(_row(scenario, f"SAC-CVAE's converged reward above {theirs[0].method}'s (Figs. 6-7)",
                             is_above(mine, seed_summary(theirs, "total_reward", _converged_reward), "total_reward"),
                             f"{mine['metrics']['total_reward']['mean']:.1f} vs "
                             f"{np.mean([_converged_reward(r) for r in theirs]):.1f} "
                             f"(last evaluation, validation seeds)", ours, theirs))
    return rows


def verdict(row):
    """The "holds here" cell: yes, **no**, or not decided (why, and what the runs measured)."""
    if not row.get("decided", True):
        return f"not decided ({row['not_decided_because']}; measured: {'yes' if row['holds'] else 'no'})"
    return "yes" if row["holds"] else "**no**"


def claim_counts(rows):
    """(hold, do not hold, not decided) among the claims `rows`."""
    decided = [r for r in rows if r.get("decided", True)]
    held = sum(bool(r["holds"]) for r in decided)
    return held, len(decided) - held, len(rows) - len(decided)


def claims_markdown(rows):

    lines = [[r["scenario"], r["claim"], verdict(r), r["evidence"]] for r in rows]
    held, not_held, undecided = claim_counts(rows)
    return (f"{held} hold, {not_held} do not, {undecided} not decided. A claim is decided where every group it "
            f"compares has at least {MIN_SEEDS} seeds and at least {MIN_DECIDING_BUDGET:,} env steps of training "
            "(planners are not trained); otherwise it reads \"not decided\", with what the runs measured.\n\n"
            + table(["scenario", "the paper's claim", "holds here", "evidence (means over seeds)"], lines, "markdown"))
