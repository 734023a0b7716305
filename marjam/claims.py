"""The source paper's claims about its results, checked against an experiment's runs.

Each claim is tested at a scenario's default point (`marjam.report.default_point`), over seeds:
a method's value is its mean over seeds, and "A above B" is SPEC 12's rule applied to the seed
values (A's mean exceeds B's by more than 10% of |B's mean| and by more than two standard
errors of the difference).  The paper's claims (Section VI):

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
"""

import numpy as np

from .evaluation import is_above
from .report import default_point, scenarios_of

NEAR = 0.1
"""'Near the best' and 'about 0' both mean within this fraction."""
BASELINES = ("sac", "ddpg", "td3", "ppo", "greedy")
LEARNED_BASELINES = ("sac", "ddpg", "td3", "ppo")
"""The baselines with a convergence curve (Figs. 6-7)."""
LOWEST_ENERGY = {"approach": "ddpg", "retreat": "sac-cvae"}
"""The method the paper finds lowest in total energy, per Eve pattern (Figs. 4-5)."""


def _converged_reward(run):
    """The mean total reward of the last periodic evaluation of the run's training curve."""
    return float(run.curve[-1]["eval"]["total_reward"]["mean"])


def _seed_summary(runs, metric, value=None):
    """The `evaluate`-shaped dict `is_above` reads, over seeds instead of episodes; `value` maps
    a run to its value (default: its evaluation's mean of `metric`)."""
    values = np.array([value(r) if value else r.value(metric) for r in runs])
    return {"episodes": len(values),
            "metrics": {metric: {"mean": float(values.mean()),
                                 "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0}}}


def _mean(runs, metric):
    return float(np.mean([r.value(metric) for r in runs]))


def check_claims(results):
    """[{scenario, claim, holds (bool), evidence (str with units)}] for every claim the runs
    can test."""
    rows = []
    for scenario in scenarios_of(results):
        jam, nojam = default_point(results, scenario, True), default_point(results, scenario, False)
        multi_eve = any(r.n_eves > 1 for r in jam + nojam)
        ours = [r for r in jam if r.run.algo == "sac-cvae"]
        ours_off = [r for r in nojam if r.run.algo == "sac-cvae"]
        if not multi_eve and ours:
            mine = _seed_summary(ours, "total_secrecy_rate")
            for algo in BASELINES:
                theirs = [r for r in jam if r.run.algo == algo]
                if theirs:
                    holds = is_above(mine, _seed_summary(theirs, "total_secrecy_rate"), "total_secrecy_rate")
                    rows.append({"scenario": scenario, "claim": f"SAC-CVAE above {theirs[0].method} in total secrecy",
                                 "holds": holds,
                                 "evidence": f"{_mean(ours, 'total_secrecy_rate'):.1f} vs "
                                             f"{_mean(theirs, 'total_secrecy_rate'):.1f} bit/s/Hz"})
            energies = {}
            for r in jam:
                if r.run.algo in ("sac-cvae", *BASELINES):
                    energies.setdefault(r.method, []).append(r)
            best_method = min(energies, key=lambda m: _mean(energies[m], "total_energy_j"))
            best = _mean(energies[best_method], "total_energy_j")
            own = _mean(ours, "total_energy_j")
            rows.append({"scenario": scenario, "claim": "SAC-CVAE's total energy near the best (within 10%)",
                         "holds": own <= (1 + NEAR) * best,
                         "evidence": f"{own:,.0f} J vs {best:,.0f} J ({best_method})"})
            lowest = _pattern_lowest_energy(jam, energies)
            if lowest is not None:
                label = lowest[0].method
                rows.append({"scenario": scenario, "claim": f"{label} lowest in total energy (the paper's Figs. 4-5)",
                             "holds": label == best_method,
                             "evidence": f"{label}: {_mean(lowest, 'total_energy_j'):,.0f} J; lowest: "
                                         f"{best_method}, {best:,.0f} J"})
            rows += _convergence_claims(scenario, jam, ours)
        if ours and ours_off:
            metric_on = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate"
            metric_off = "min_total_secrecy_rate_unclipped" if multi_eve else "total_secrecy_rate_unclipped"
            on, off = _mean(ours, metric_on), _mean(ours_off, metric_off)
            if multi_eve:
                rows.append({"scenario": scenario, "claim": "non-jamming min total secrecy (unclipped) negative",
                             "holds": off < 0, "evidence": f"{off:.1f} bit/s/Hz"})
            else:
                rows.append({"scenario": scenario, "claim": "non-jamming total secrecy (unclipped) about 0",
                             "holds": abs(off) <= NEAR * abs(on),
                             "evidence": f"{off:.1f} bit/s/Hz (jamming: {on:.1f})"})
            on_summary = _seed_summary(ours, metric_on)
            off_summary = _seed_summary(ours_off, metric_off)
            off_summary["metrics"][metric_on] = off_summary["metrics"].pop(metric_off)
            rows.append({"scenario": scenario, "claim": "jamming above non-jamming (SAC-CVAE)",
                         "holds": is_above(on_summary, off_summary, metric_on),
                         "evidence": f"{on:.1f} vs {off:.1f} bit/s/Hz"})
    return rows


def _pattern_lowest_energy(jam, energies):
    """The runs of the method the paper finds lowest in energy for this scenario's one Eve's
    pattern (`LOWEST_ENERGY`), or None."""
    from .experiments import run_scenario

    algo = LOWEST_ENERGY.get(run_scenario(jam[0].run).eves[0].pattern)
    matches = [runs for runs in energies.values() if runs[0].run.algo == algo]
    return matches[0] if matches else None


def _convergence_claims(scenario, jam, ours):
    """SAC-CVAE's converged reward above each learned baseline's (Figs. 6-7)."""
    rows = []
    ours = [r for r in ours if r.curve]
    if not ours:
        return rows
    mine = _seed_summary(ours, "total_reward", _converged_reward)
    for algo in LEARNED_BASELINES:
        theirs = [r for r in jam if r.run.algo == algo and r.curve]
        if theirs:
            rows.append({"scenario": scenario,
                         "claim": f"SAC-CVAE's converged reward above {theirs[0].method}'s (Figs. 6-7)",
                         "holds": is_above(mine, _seed_summary(theirs, "total_reward", _converged_reward),
                                           "total_reward"),
                         "evidence": f"{mine['metrics']['total_reward']['mean']:.1f} vs "
                                     f"{np.mean([_converged_reward(r) for r in theirs]):.1f} "
                                     f"(last evaluation, validation seeds)"})
    return rows


def claims_markdown(rows):
    from .report import markdown_table

    lines = [[r["scenario"], r["claim"], "yes" if r["holds"] else "**no**", r["evidence"]] for r in rows]
    return markdown_table(["scenario", "the paper's claim", "holds here", "evidence (means over seeds)"], lines)
