"""The source paper's claims about its results, checked against an experiment's runs.

Each claim is tested at a scenario's default point (`marjam.analysis.results.default_point`) with
every learner it compares read at one training budget, which its evidence names: of the budgets
SAC-CVAE was trained at, the one where the most of them have enough seeds to decide, then the
most have runs, the largest of those (a pair that shares no budget is not compared: "not
decided"); planners beside them.  Over seeds:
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

from ..evaluation import is_above, why_not_above
from ..tables import table
from ..runs.methods import METHODS, OURS, PAPER_METHODS
from .results import default_point, scenario_name, scenarios_of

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


def _row(scenario, claim, holds, evidence, *compared, budget=None, reason="", unread=""):
    """One claim's row.  `budget`: the env steps its learners were read at (one for all);
    `reason`: why it does not hold, in words (the part of the "above" rule that failed);
    `unread`: why the runs could not be compared at all (no budget they share): then it is not
    decided and ``holds`` is None."""
    decided, why = decision(*compared)
    if unread:
        decided, why, holds = False, unread, None
    if budget:
        evidence += f" (at {budget:,} env steps)"
    return {"scenario": scenario, "claim": claim, "holds": None if holds is None else bool(holds),
            "evidence": evidence, "decided": decided, "not_decided_because": why,
            "reason": "" if holds else reason}


def _above(scenario, claim, ours, theirs, metric, evidence, budget, value=None):
    """The row of "`ours` above `theirs` on `metric`" by the rule, over seeds."""
    mine, other = seed_summary(ours, metric, value), seed_summary(theirs, metric, value)
    return _row(scenario, claim, is_above(mine, other, metric), evidence, ours, theirs, budget=budget,
                reason=why_not_above(mine, other, metric))


def _at_one_budget(results, scenario, jamming, algos):
    """(budget, {algo: its runs there}, [algos not run there]): the trained `algos` read at one
    training budget, never each at its own: of the budgets SAC-CVAE was trained at, the one where
    the most of them have the MIN_SEEDS seeds a decision needs, then the most have runs at all,
    the largest of those (so a longer run still training, with fewer seeds, does not turn a
    decided row into an undecided one); planners beside them as they are.  (None, {}, algos)
    where SAC-CVAE has no run."""
    budgets = sorted({r.run.steps for r in results if r.run.trained and r.run.algo == OURS
                      and scenario_name(r.run) == scenario and r.run.jamming == jamming}, reverse=True)
    best, best_rank = None, None
    for budget in budgets:
        point = _point(results, scenario, jamming, steps=budget)
        runs = {algo: [r for r in point if r.run.algo == algo] for algo in algos}
        runs = {algo: members for algo, members in runs.items() if members}
        decidable = sum(len({r.run.seed for r in members}) >= MIN_SEEDS for members in runs.values())
        rank = decidable, len(runs)
        if OURS in runs and (best is None or rank > best_rank):
            best, best_rank = (budget, runs), rank
    if best is None:
        return None, {}, list(algos)
    return best[0], best[1], [algo for algo in algos if algo not in best[1]]


def _budgets_note(results, scenario, jamming, algos):
    """Where `algos` were trained on `scenario` ("SAC-CVAE: 40,000; TD3: 120,000, 400,000 env steps")."""
    parts = []
    for algo in algos:
        steps = sorted({r.run.steps for r in results if r.run.algo == algo and r.run.trained
                        and scenario_name(r.run) == scenario and r.run.jamming == jamming})
        if steps:
            parts.append(f"{METHODS[algo].label}: {', '.join(f'{b:,}' for b in steps)}")
    return "; ".join(parts) + " env steps"


def _point(results, scenario, jamming, steps=None):
    """The scenario's default point (`default_point`) at the defaults: no preset's runs, no older
    update's (`marjam.analysis.results.NAMED`), for the claims are about the methods as they are."""
    return [r for r in default_point(results, scenario, jamming, steps=steps) if not r.named]


def _present(results, scenario, jamming, algo):
    """Whether `algo` has runs at the scenario's default point (at any budget)."""
    return any(r.run.algo == algo for r in _point(results, scenario, jamming))


def check_claims(results):
    """[{scenario, claim, holds (bool: what the runs measure; None where they could not be compared),
    evidence (str with units and the budget read at), decided (bool, `decision`), not_decided_because
    (str), reason (why it does not hold)}] for every claim the runs can test.  Every row reads the
    learners it compares at one training budget (`_at_one_budget`)."""
    rows = []
    for scenario in scenarios_of(results):
        multi_eve = any(r.n_eves > 1 for r in results if scenario_name(r.run) == scenario)
        if not multi_eve and _present(results, scenario, True, OURS):
            secrecy, converged = _pairwise_claims(results, scenario)
            rows += secrecy + _energy_claims(results, scenario) + converged
        rows += _non_jamming_claims(results, scenario, multi_eve)
    return rows


def _pairwise_claims(results, scenario):
    """(rows of SAC-CVAE above each baseline in total secrecy, rows of its converged reward above
    each learned baseline's, Figs. 6-7): each pair read at one budget, a pair that shares none not
    decided."""
    secrecy, converged = [], []
    for algo in BASELINES:
        if not _present(results, scenario, True, algo):
            continue
        budget, runs, missing = _at_one_budget(results, scenario, True, (OURS, algo))
        label = METHODS[algo].label
        claims = [(f"SAC-CVAE above {label} in total secrecy", "total_secrecy_rate", None)]
        if algo in LEARNED_BASELINES:
            claims.append((f"SAC-CVAE's converged reward above {label}'s (Figs. 6-7)", "total_reward",
                           _converged_reward))
        for claim, metric, value in claims:
            rows = secrecy if value is None else converged
            if missing:
                rows.append(_row(scenario, claim, None, "not compared", unread="no training budget both were run at ("
                                 + _budgets_note(results, scenario, True, (OURS, algo)) + ")"))
                continue
            ours, theirs = runs[OURS], runs[algo]
            if value is not None:
                ours, theirs = [r for r in ours if r.curve], [r for r in theirs if r.curve]
                if not ours or not theirs:
                    continue
                evidence = (f"{np.mean([value(r) for r in ours]):.1f} vs {np.mean([value(r) for r in theirs]):.1f} "
                            "(last evaluation, validation seeds)")
                claim = claim.replace(label, theirs[0].method)
            else:
                evidence = f"{_mean(ours, metric):.1f} vs {_mean(theirs, metric):.1f} bit/s/Hz"
                claim = claim.replace(label, theirs[0].method)
            rows.append(_above(scenario, claim, ours, theirs, metric, evidence, budget, value))
    return secrecy, converged


def _energy_claims(results, scenario):
    """SAC-CVAE's energy near the best of the paper's methods, and the pattern's lowest (Figs. 4-5),
    every learner read at one budget; the learners not run there are named."""
    budget, runs, missing = _at_one_budget(results, scenario, True, (OURS, *BASELINES))
    missing = [METHODS[a].label for a in missing if _present(results, scenario, True, a)]
    energies = {members[0].method: members for members in runs.values()}
    best_method = min(energies, key=lambda m: _mean(energies[m], "total_energy_j"))
    best, own = _mean(energies[best_method], "total_energy_j"), _mean(runs[OURS], "total_energy_j")
    absent = f"; not run at this budget: {', '.join(missing)}" if missing else ""
    rows = [_row(scenario, "SAC-CVAE's total energy near the best (within 10%)", own <= (1 + NEAR) * best,
                 f"{own:,.0f} J vs {best:,.0f} J ({best_method}{absent})", *energies.values(), budget=budget,
                 reason=f"{own / best - 1:.0%} above the lowest" if best > 0 else "")]
    lowest = _pattern_lowest_energy(runs, scenario)
    if lowest is not None:
        label = lowest[0].method
        rows.append(_row(scenario, f"{label} lowest in total energy (the paper's Figs. 4-5)", label == best_method,
                         f"{label}: {_mean(lowest, 'total_energy_j'):,.0f} J; lowest: {best_method}, {best:,.0f} J"
                         f"{absent}", *energies.values(), budget=budget, reason=f"{best_method} is lower"))
    return rows


def _non_jamming_claims(results, scenario, multi_eve):
    """The non-jamming approach's secrecy about 0 (one Eve) or negative (several), and jamming above
    it: SAC-CVAE with and without jamming at one budget."""
    if not (_present(results, scenario, True, OURS) and _present(results, scenario, False, OURS)):
        return []
    budgets = [b for b in sorted({r.run.steps for r in results if r.run.algo == OURS and not r.run.jamming
                                  and scenario_name(r.run) == scenario}, reverse=True)]
    for budget in budgets:
        ours = [r for r in _point(results, scenario, True, steps=budget) if r.run.algo == OURS]
        ours_off = [r for r in _point(results, scenario, False, steps=budget) if r.run.algo == OURS]
        if ours and ours_off:
            break
    else:
        return [_row(scenario, "jamming above non-jamming (SAC-CVAE)", None, "not compared",
                     unread="no training budget both were run at (jamming: "
                     + _budgets_note(results, scenario, True, (OURS,)) + "; non-jamming: "
                     + _budgets_note(results, scenario, False, (OURS,)) + ")")]
    metric_on = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate"
    metric_off = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate_unclipped"
    on, off = _mean(ours, metric_on), _mean(ours_off, metric_off)
    rows = []
    if multi_eve:
        rows.append(_row(scenario, "non-jamming min total secrecy (unclipped) negative", off < 0,
                         f"{off:.1f} bit/s/Hz", ours_off, budget=budget, reason="not negative"))
    else:
        rows.append(_row(scenario, "non-jamming total secrecy (unclipped) about 0", abs(off) <= NEAR * abs(on),
                         f"{off:.1f} bit/s/Hz (jamming: {on:.1f})", ours, ours_off, budget=budget,
                         reason=f"{abs(off) / abs(on):.0%} of jamming's" if on else ""))
    on_summary, off_summary = seed_summary(ours, metric_on), seed_summary(ours_off, metric_off)
    off_summary["metrics"][metric_on] = off_summary["metrics"].pop(metric_off)
    rows.append(_row(scenario, "jamming above non-jamming (SAC-CVAE)", is_above(on_summary, off_summary, metric_on),
                     f"{on:.1f} vs {off:.1f} bit/s/Hz", ours, ours_off, budget=budget,
                     reason=why_not_above(on_summary, off_summary, metric_on)))
    return rows


def _pattern_lowest_energy(runs, scenario):
    """The runs of the method the paper finds lowest in energy for this scenario's one Eve's
    pattern (`LOWEST_ENERGY`), among `runs` ({algo: runs}), or None."""
    from ..experiments import run_scenario

    first = next(iter(runs.values()))[0]
    return runs.get(LOWEST_ENERGY.get(run_scenario(first.run).eves[0].pattern))


def verdict(row):
    """The "holds here" cell: yes, **no** (and which part of the rule failed), or not decided (why,
    and what the runs measured where they could be compared)."""
    if not row.get("decided", True):
        if row["holds"] is None:
            return f"not decided ({row['not_decided_because']})"
        return f"not decided ({row['not_decided_because']}; measured: {'yes' if row['holds'] else 'no'})"
    if row["holds"]:
        return "yes"
    return f"**no** ({row['reason']})" if row.get("reason") else "**no**"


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
