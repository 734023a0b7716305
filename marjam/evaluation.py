"""Evaluating a policy: K seeded episodes stepped as one batch, summarised as
docs/MODEL.md, "Evaluation protocol", asks.

Episode k of an evaluation seeded ``s`` is the episode a single environment
plays after ``reset(seed=s + k)`` (copy k of a `BatchedSimulator` seeded ``s``),
so every number here can be reproduced with `marjam.parallel_env`.

Per-episode metrics, summed over the N slots of the episode (docs/MODEL.md, "Channels and rates" and
"Evaluation protocol"):

=================================== ========== ===============================================
name                                unit       what
=================================== ========== ===============================================
``total_reward``                    (none)     sum_n r[n]
``total_secrecy_rate``              bit/s/Hz   sum_n C_s[n], C_s = min_m max(0, R_M - R_Em)
``min_total_secrecy_rate``          bit/s/Hz   min_m sum_n max(0, R_M - R_Em)
``total_secrecy_rate_unclipped``    bit/s/Hz   sum_n min_m (R_M - R_Em)
``min_total_secrecy_rate_unclipped`` bit/s/Hz  min_m sum_n (R_M - R_Em)
``total_energy_j``                  J          propulsion energy of every UAV taking part
``rate_violations``                 slots      slots with R_M <= R_min (C5)
``interference_violations``         slots      slots with jammer power at the MU > I_0 (C8)
=================================== ========== ===============================================

Since a sum of minima never exceeds the minimum of the sums,
``total_secrecy_rate <= min_total_secrecy_rate`` (equal for M = 1), and the
same holds for the unclipped pair.
"""

import sys

import numpy as np
from tqdm import tqdm

from .errors import InvalidInput
from .scenario import load_scenario
from .sim.simulator import BatchedSimulator
from .tables import table
from .validation import integer

__all__ = ["MAX_EPISODES", "METRICS", "check_evaluation_memory", "evaluate", "evaluation_bytes", "format_comparison",
           "format_results", "is_above", "why_not_above"]

MAX_EPISODES = 100_000
"""The most episodes one evaluation plays (``--episodes``, ``eval_episodes``): its episodes are
simulated at once, as that many copies; far more than any result needs (the protocol's 10)."""
WORKING_FACTOR = 4
"""Bytes an evaluation holds per copy, over the simulator's own arrays: the observations and
state a policy is handed and the batch it builds from them (a learned policy's normalised inputs
and its networks' activations), each a few times the copy's vectors."""

METRICS = {
    # name: (label, unit)
    "total_reward": ("total reward", ""),
    "total_secrecy_rate": ("total secrecy rate", "bit/s/Hz"),
    "min_total_secrecy_rate": ("min total secrecy rate (over Eves)", "bit/s/Hz"),
    "total_secrecy_rate_unclipped": ("total secrecy rate, unclipped", "bit/s/Hz"),
    "min_total_secrecy_rate_unclipped": ("min total secrecy rate, unclipped", "bit/s/Hz"),
    "total_energy_j": ("total propulsion energy", "J"),
    "rate_violations": ("MU rate violations", "slots"),
    "interference_violations": ("interference violations", "slots"),
}
"""The per-episode metrics, in report order, with a label and a unit each."""

_COUNTS = ("rate_violations", "interference_violations")


def evaluate(scenario, policy, episodes=10, seed=1000, progress=True, recorder=None, estimator=None):
    """Run `episodes` episodes of `policy` (episode k seeded ``seed + k``) and summarise them.

    scenario: a `Scenario`, a path or a shipped name (the one to run: for
    `nojam` the scenario `make_policy` returned).  policy: a
    `marjam.policies.Policy`.  A tqdm bar over the slots goes to stderr when
    `progress`.  Returns the dict of docs/MODEL.md, "Evaluation protocol": ``scenario``, ``policy``,
    ``episodes``, ``seed``, ``metrics`` (name -> mean, std (ddof = 1; 0.0 for
    one episode), min, max) and ``per_episode`` (``seed`` and every metric),
    as plain Python numbers.  A `marjam.episodes.EpisodeRecorder` given as `recorder`
    records every episode slot by slot, each Eve's estimate taken from `estimator` (an object
    with ``estimates(eve_hist)``, see `EpisodeRecorder.begin`; default: the policy's
    ``estimator`` attribute where it has one, the LSTM transform of a learned policy's inputs;
    none: the last observation, held).
    """
    scenario = load_scenario(scenario)
    episodes, seed = integer(episodes, "episodes", minimum=1), integer(seed, "seed", minimum=0)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if episodes > MAX_EPISODES:
        raise InvalidInput(f"episodes: {episodes:,}: at most {MAX_EPISODES:,} episodes are evaluated at once")
    check_evaluation_memory(scenario, episodes, getattr(policy, "scratch_copies", 0), recorder is not None)
    sim = BatchedSimulator(scenario, num_envs=episodes, seed=seed, autoreset=False)
    policy.bind(sim)
    B, M = episodes, sim.n_eves
    sums = {name: np.zeros(B) for name in METRICS}
    per_eve = np.zeros((B, M))  # sum_n max(0, R_M - R_Em)
    per_eve_unclipped = np.zeros((B, M))  # sum_n (R_M - R_Em)

    obs_alice, obs_bobs, state = sim.reset()
    if recorder is not None:
        if estimator is None:
            estimator = getattr(policy, "estimator", None)
        recorder.begin(sim, seed, policy.name, estimator)
    for _ in tqdm(range(sim.slots), desc=f"{scenario.name}/{policy.name}", unit="slot", file=sys.stderr,
                  disable=not progress, leave=False):
        result = sim.step(policy.act(obs_alice, obs_bobs, state))
        obs_alice, obs_bobs, state = result.obs_alice, result.obs_bobs, result.state
        sums["total_reward"] += sim.reward
        sums["total_secrecy_rate"] += sim.secrecy
        sums["total_secrecy_rate_unclipped"] += sim.secrecy_unclipped
        per_eve += np.maximum(sim.secrecy_eve, 0.0)
        per_eve_unclipped += sim.secrecy_eve
        sums["total_energy_j"] += sim.energy_j.sum(axis=1)
        sums["rate_violations"] += sim.violations[:, 0]
        sums["interference_violations"] += sim.violations[:, 1]
        if recorder is not None:
            recorder.record(sim)
    sums["min_total_secrecy_rate"] = per_eve.min(axis=1)
    sums["min_total_secrecy_rate_unclipped"] = per_eve_unclipped.min(axis=1)

    per_episode = []
    for k in range(B):
        row = {"seed": seed + k}
        for name in METRICS:
            row[name] = int(round(sums[name][k])) if name in _COUNTS else float(sums[name][k])
        per_episode.append(row)
    return {
        "scenario": scenario.name,
        "policy": policy.name,
        "episodes": episodes,
        "seed": seed,
        "metrics": {name: _summary(sums[name]) for name in METRICS},
        "per_episode": per_episode,
    }


def _array_bytes(sim):
    return sum(a.nbytes for a in vars(sim).values() if isinstance(a, np.ndarray))


def evaluation_bytes(scenario, episodes, scratch_copies=0, recording=False):
    """About the bytes evaluating `episodes` episodes of `scenario` allocates: per copy, the
    simulator's arrays (measured: a simulator of two copies less one of one, so that what the
    copies share, the vessel's bank, is not counted per copy) times `WORKING_FACTOR`; the
    `scratch_copies` a policy clones each slot (greedy's candidates); with `recording`, every
    episode's arrays (`marjam.episodes.EpisodeRecorder`)."""
    scenario = load_scenario(scenario)
    one, two = (BatchedSimulator(scenario, num_envs=n, seed=0, autoreset=False) for n in (1, 2))
    per_copy = _array_bytes(two) - _array_bytes(one)
    n, u, m = scenario.time.slots, len(one.agents), one.n_eves
    recorded = 8 * ((n + 1) * (3 * u + 7 * m + 6 + u) + n * (2 * u + 2 * m + 5)) if recording else 0
    scratch = int(scratch_copies)  # the clones, and each episode's row of their rewards
    return episodes * (WORKING_FACTOR * per_copy + recorded + 8 * scratch) + scratch * WORKING_FACTOR * per_copy


def check_evaluation_memory(scenario, episodes, scratch_copies=0, recording=False):
    """Refuse (`InvalidInput`) an evaluation whose copies the machine's available memory cannot
    hold (`evaluation_bytes`, at most 90% of it), before anything is allocated."""
    import psutil

    needed = evaluation_bytes(scenario, episodes, scratch_copies, recording)
    free = psutil.virtual_memory().available
    if needed <= 0.9 * free:
        return
    fits = max(episodes * 9 * free // (10 * needed), 0)
    raise InvalidInput(f"episodes: {episodes:,}: evaluating them needs about {needed / 2 ** 30:.1f} GiB (the "
                       f"{episodes:,} episodes are simulated at once{', and recorded' if recording else ''}), but "
                       f"{free / 2 ** 30:.1f} GiB is available: evaluate fewer (about {fits:,} fit), or free memory")


def _summary(values):
    values = np.asarray(values, dtype=float)
    return {
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
        "min": float(values.min()),
        "max": float(values.max()),
    }


def _with_unit(value, unit, count=False):
    return (f"{value:,.0f} {unit}" if count else f"{value:,.2f} {unit}").rstrip()


_PER_EVE = {"min_total_secrecy_rate": "total_secrecy_rate",
            "min_total_secrecy_rate_unclipped": "total_secrecy_rate_unclipped"}
"""The metrics over Eves and the totals they equal when there is one Eve."""


_PER_EVE_NOTE = ("  (min total secrecy rate: the smallest of the Eves' episode totals; the total secrecy rate sums "
                 "each slot's smallest, so it can be the lower)")


def _one_eve(results):
    """Whether every episode's minimum over Eves equals its total (one Eve: the row would repeat it)."""
    episodes = results.get("per_episode") or []
    return bool(episodes) and all(row.get(m) == row.get(total) for row in episodes for m, total in _PER_EVE.items())


def format_results(results):
    """The `evaluate` dict as a human-readable table: mean ± std, min and max, each with its unit
    (one episode: its values alone).  The minimum over Eves is shown only where it differs from
    the total (several Eves), with why it can be the larger."""
    k, s = results["episodes"], results["seed"]
    seeds = f"seed {s}" if k == 1 else f"seeds {s}-{s + k - 1}"
    header = (f"scenario {results['scenario']}, policy {results['policy']}: "
              f"{k} episode{'s' if k != 1 else ''} ({seeds})")
    one_eve = _one_eve(results)
    rows = []
    for name, summary in results["metrics"].items():
        if one_eve and name in _PER_EVE:
            continue  # with one Eve the minimum over Eves repeats the total
        label, unit = METRICS.get(name, (name, ""))
        if k == 1:
            rows.append((label, _with_unit(summary["mean"], unit, count=name in _COUNTS)))
            continue
        rows.append((label,
                     f"{summary['mean']:,.2f} ± {_with_unit(summary['std'], unit)}",
                     _with_unit(summary["min"], unit, count=name in _COUNTS),
                     _with_unit(summary["max"], unit, count=name in _COUNTS)))
    columns = ("metric", "value") if k == 1 else ("metric", "mean ± std", "min", "max")
    notes = "  (the reward has no unit; violations count slots)"
    if not one_eve and any(name in results["metrics"] for name in _PER_EVE):
        notes += "\n" + _PER_EVE_NOTE
    return f"{header}\n" + table(columns, rows, indent="  ") + notes


def is_above(a, b, metric):
    """docs/MODEL.md, "Evaluation protocol": policy A is above B on `metric` when A's mean
    exceeds B's by more than 10% of |B's mean| and by more than two standard errors of the
    difference."""
    return not why_not_above(a, b, metric)


def why_not_above(a, b, metric):
    """Which part of the "above" rule (`is_above`) A fails against B, in words ("" where A is
    above): "below", "within 10%" or "within two standard errors (gap G, 2 SE S)"."""
    ma, mb = a["metrics"][metric], b["metrics"][metric]
    gap = ma["mean"] - mb["mean"]
    standard_error = np.sqrt(ma["std"] ** 2 / a["episodes"] + mb["std"] ** 2 / b["episodes"])
    if gap <= 0:
        return "below"
    if gap <= 0.1 * abs(mb["mean"]):
        return "within 10%"
    if gap <= 2.0 * standard_error:
        return f"within two standard errors (gap {gap:,.1f}, 2 SE {2 * standard_error:,.1f})"
    return ""


def format_comparison(results, metrics=("total_reward", "total_secrecy_rate", "min_total_secrecy_rate",
                                        "total_energy_j", "rate_violations", "interference_violations")):
    """Several `evaluate` dicts side by side (mean ± std per metric); the first is compared with
    each of the others by the rule of docs/MODEL.md, "Evaluation protocol" ("above", for reward
    and secrecy)."""
    first = results[0]
    one_eve = all(_one_eve(r) for r in results)
    rows = []
    for name in metrics:
        if one_eve and name in _PER_EVE:
            continue
        label, unit = METRICS[name]
        rows.append([f"{label} ({unit})" if unit else label]
                    + [f"{r['metrics'][name]['mean']:,.2f} ± {r['metrics'][name]['std']:,.2f}" for r in results])
    k, s = first["episodes"], first["seed"]
    lines = [f"scenario {first['scenario']}: {k} episodes (seeds {s}-{s + k - 1}), mean ± std",
             table(["metric"] + [r["policy"] for r in results], rows, indent="  ").rstrip("\n")]
    if not one_eve and any(name in _PER_EVE for name in metrics):
        lines.append(_PER_EVE_NOTE)
    for other in results[1:]:
        verdicts = [f"{METRICS[m][0]}: {'above' if is_above(first, other, m) else 'not above'}"
                    for m in ("total_reward", "total_secrecy_rate")]
        lines.append(f"  {first['policy']} vs {other['policy']} (the evaluation protocol's rule): " + "; ".join(verdicts))
    return "\n".join(lines)
