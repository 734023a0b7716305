"""Has a training curve flattened?  The rule a budget is chosen by: the mean periodic
evaluation (validation seeds) over the last quarter of a run changes by less than `FLAT` of the
mean over the quarter before, up or down.  A curve whose last quarter gains more is *rising*: its
budget is too small.  One whose last quarter loses more is *falling*, not flattened: its best came
before its last quarter, so the run ends with an earlier policy (its best validation evaluation),
and a larger budget would not be read as "upon convergence" either; the claims read it at the
budget it shares with what it is compared with (`marjam.analysis.claims`), and its row here says
"falling".

A run's quarter means are the means of its evaluations whose env steps fall in (1/2, 3/4] and
(3/4, 1] of its budget; a group's (every grid axis but the seed) are the means of its runs'; the
change is the last quarter's gain over |the quarter before|.
"""

import numpy as np

from ..tables import table
from .results import groups

FLAT = 0.05
"""A curve whose last quarter changes by less than this fraction of the quarter before has flattened."""


def quarter_means(curve, budget):
    """(mean evaluation total reward over the third quarter of the budget, over the last quarter);
    None where a quarter holds no evaluation."""
    def mean(low, high):
        values = [line["eval"]["total_reward"]["mean"] for line in curve if low * budget < line["env_steps"] <= high * budget]
        return float(np.mean(values)) if values else None

    return mean(0.5, 0.75), mean(0.75, 1.0)


def convergence_rows(results):
    """One dict per trained group: scenario, method, w_secrecy, w_energy, steps, seeds, the
    third and last quarters' means over seeds, the change (a fraction), the curve's shape
    ("flattened", "rising" or "falling") and whether it flattened."""
    rows = []
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        if not steps:
            continue  # a planner: no curve
        quarters = [quarter_means(m.curve, steps) for m in members]
        quarters = [q for q in quarters if None not in q]
        if not quarters:
            continue
        third, last = (float(np.mean(values)) for values in zip(*quarters))
        change = (last - third) / abs(third) if third else float("inf") if last > third else 0.0
        rows.append({"scenario": scenario, "method": method, "w_secrecy": w1, "w_energy": w2, "steps": steps,
                     "seeds": len(quarters), "third_quarter": third, "last_quarter": last, "change": change,
                     "curve": "flattened" if abs(change) < FLAT else "rising" if change > 0 else "falling",
                     "flattened": bool(abs(change) < FLAT)})
    return rows


def convergence_markdown(rows):
    flat = sum(row["flattened"] for row in rows)
    lines = [[row["scenario"], row["method"], f"{row['w_secrecy']:g} / {row['w_energy']:g}", f"{row['steps']:,}",
              row["seeds"], f"{row['third_quarter']:.1f}", f"{row['last_quarter']:.1f}", f"{100 * row['change']:+.1f}%",
              {"flattened": "yes", "rising": "**no** (rising)", "falling": "no (falling)"}[row["curve"]]]
             for row in rows]
    falling = sum(row["curve"] == "falling" for row in rows)
    return (f"The mean evaluation total reward (validation seeds, mean over seeds) over the third and the last "
            f"quarter of each trained group's budget; a curve has flattened where the last quarter changes by "
            f"less than {FLAT:.0%} of the third, up or down (`marjam.analysis.convergence`). {flat} of {len(rows)} "
            f"groups have; {falling} fall (their best came earlier, and the run ends with its best validation "
            "policy), the rest still rise.\n\n"
            + table(["scenario", "method", "w1 / w2", "budget (env steps)", "seeds", "third quarter",
                     "last quarter", "change", "flattened"], lines, "markdown"))


__all__ = ["FLAT", "convergence_markdown", "convergence_rows", "quarter_means"]
