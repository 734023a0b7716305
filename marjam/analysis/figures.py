"""The report's figures, one PNG each, drawn from finished runs (`marjam.analysis.report.RunResult`).

Unless a figure is about the axis it varies, it shows each scenario's *default point*: the
scenario's own reward weights, each algorithm's own predictor default (the LSTM for SAC-CVAE
only), the per-agent actors and each method's largest training budget (planners, which are not
trained, beside them); a figure whose methods were read at different budgets says which.

How the figures draw a group of seeds (`plotted_interval`): a bar or point is the mean over
seeds, its whisker the 95% t interval (`marjam.analysis.report.mean_ci95`), and each seed's own value
a small black dot.  A quantity that cannot be negative (`NON_NEGATIVE`: the clipped secrecy
rates, energy, counts of violating slots) has its whisker cut at 0: with three seeds the t
interval is wide and symmetric, and would otherwise reach below what the quantity can be.
An axis that does not start at 0 (total energy, whose differences are a few percent of it;
`zoomed_limits`) says where it starts in its label, and draws points rather than bars, whose
lengths would then mislead.  The convergence curves' bands are the range over seeds (min to
max).  Every figure comes with a caption (`READING`, plus what is missing from it and why),
which the results page prints under it.

============================== ==================================================================
file                           what
============================== ==================================================================
fig03_jamming_vs_nonjamming    total secrecy with jamming and without (unclipped), single-Eve
                               scenarios (paper Fig. 3)
fig04_05_objectives_<s>        total secrecy and total energy by method (Figs. 4-5)
fig06_07_convergence_<s>       evaluation total reward against env steps: SAC-CVAE against each
                               group of baselines in its own panel, planners as lines (Figs. 6-7)
fig08_09_trajectories_<s>      SAC-CVAE's 3D trajectories and secrecy per slot (Figs. 8-9)
fig10_weights                  total secrecy and energy against w1 (w1 + w2 = 1) (Fig. 10)
fig11_min_secrecy_multi_eve    minimum total secrecy (unclipped) with and without jamming,
                               scenarios with several Eves (Fig. 11)
ablation                       SAC, SAC + LSTM, SAC-CVAE (no LSTM), SAC-CVAE (appendix)
predictor_error                Eve position error where the Eve was not seen: LSTM against the
                               last observation held (appendix)
pareto                         secrecy against energy over the weights, fronts and hypervolumes
upper_bound                    each method's total reward against the offline upper bound
layouts                        decentralised (per-agent) against centralised (joint) actors
============================== ==================================================================
"""

import dataclasses
import math
import textwrap
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter, NullFormatter  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from ..episodes import OBSERVED, PREDICTED, load_episodes  # noqa: E402
from ..evaluation import METRICS  # noqa: E402
from ..files import write_figure  # noqa: E402
from ..runs.methods import FLOORS, METHODS, PAPER_METHODS, PLANNERS  # noqa: E402
from ..runs.methods import label as method_label  # noqa: E402
from .results import (  # noqa: E402
    best_over_starts,
    steps_note,
    default_point,
    groups,
    mean_ci95,
    scenario_name,
    scenarios_of,
    shared_steps,
)

DPI = 110
LOG_STEPS_SPREAD = 4
"""Where the longest trained budget in a convergence figure exceeds the shortest by more than this
factor, its env-steps axis is logarithmic."""
THOUSANDS = FuncFormatter(lambda steps, _: f"{steps / 1000:g}k" if abs(steps) >= 1000 else f"{steps:g}")
"""A linear env-steps axis's labels: six-digit budgets' labels run into each other."""
ABLATION = {("sac", False): "SAC", ("sac", True): "SAC + LSTM", ("sac-cvae", False): "SAC-CVAE (no LSTM)",
            ("sac-cvae", True): "SAC-CVAE"}
NON_NEGATIVE = frozenset({"total_secrecy_rate", "min_total_secrecy_rate", "total_energy_j", "rate_violations",
                          "interference_violations"})
"""Metrics no run can have below 0 (secrecy clipped per slot, energy, counts of slots): their
plotted intervals stop at 0."""
CONVERGENCE_PANELS = (("SAC", ("sac",)), ("DDPG and TD3", ("ddpg", "td3")), ("PPO", ("ppo",)))
"""Figs. 6-7's panels: SAC-CVAE against each group of learned baselines (a panel per group, so no
panel carries more than three curves); other trained methods get a panel of their own."""
OURS_COLOUR = "tab:blue"
CURVE_COLOURS = ("tab:orange", "tab:green", "tab:red", "tab:purple", "tab:olive", "tab:cyan")
KJ_PER_J = 1e-3
"""Energy is drawn in kJ (the tables keep J)."""

CAPTIONS = {
    "fig03": "Fig. 3: total secrecy rate, jamming against non-jamming (unclipped)",
    "fig04_05": "Figs. 4-5: objectives by method",
    "fig06_07": "Figs. 6-7: convergence",
    "fig08_09": "Figs. 8-9: SAC-CVAE's trajectories",
    "fig10": "Fig. 10: weight sensitivity",
    "fig11": "Fig. 11: minimum total secrecy rate with several Eves, jamming against non-jamming (unclipped)",
    "ablation": "Ablation: SAC, SAC + LSTM, SAC-CVAE (no LSTM), SAC-CVAE",
    "predictor_error": "The predictor's error where the Eve is unseen",
    "pareto": "Pareto fronts of secrecy against energy",
    "upper_bound": "Gap to the offline upper bound",
    "layouts": "Decentralised (per-agent) against centralised (joint) execution",
}
"""A title per figure, by file-name prefix."""
_SEEDS = ("Bars: mean over seeds; whiskers: 95% t interval, cut at 0 where the quantity cannot be negative; "
          "black dots: single seeds; the number by a bar is its mean.")
READING = {
    "fig03": "Total secrecy rate with the jammers on (clipped per slot, as the reward counts it: never below 0) "
             "and off (unclipped, as the paper plots it: below 0 where an Eve hears Alice better than the vessel "
             "does), for each method run both ways at the default point, its jamming runs at its non-jamming "
             "runs' budget. " + _SEEDS,
    "fig04_05": "Left: total secrecy rate (clipped per slot: never below 0) of every method at the default point. "
                "Right: total propulsion energy, as points, since its axis is zoomed on the data (the label says "
                "where it starts): the methods differ by a few percent of it. " + _SEEDS,
    "fig06_07": "Evaluation total reward (on the validation seeds, 2000 on) against training env steps, at the "
                "default point: SAC-CVAE (blue) in every panel against one group of baselines. Lines: mean over "
                "seeds; bands: range over seeds (min to max). The planners are not trained: each is a horizontal "
                "line at its mean total reward over seeds on the test seeds (1000 on). The panels share their "
                "y axis; where the learners' budgets differ by more than 4x, the env-steps axis is logarithmic.",
    "fig08_09": "The first evaluation episode of SAC-CVAE's lowest seed at the default point. Left: the 3D tracks "
                "of Alice (the relay), the jammers (bob_*), the Eves (dashed) and the vessel (MU); a dot marks "
                "where a UAV's or an Eve's track starts, a cross where it ends, the square where the vessel ends "
                "(its start is the other end of its line). Right: the secrecy rate per slot (the minimum "
                "over Eves; per Eve, dashed, with several).",
    "fig10": "Total secrecy rate and total energy against the secrecy weight w1 (w2 = 1 - w1) for every method "
             "run at two or more weightings. Points: mean over seeds; whiskers: 95% t interval, cut at 0; the "
             "methods are shifted sideways a little so that their whiskers do not overlap. The energy axis is "
             "zoomed on the data (the label says where it starts).",
    "fig11": "The minimum over Eves of the total secrecy rate, unclipped, with the jammers on and off, for each "
             "method run both ways at the default point of a scenario with several Eves, its jamming runs at its "
             "non-jamming runs' budget. " + _SEEDS,
    "ablation": "Total reward and total secrecy rate (clipped) of SAC and SAC-CVAE, each with and without the "
                "LSTM predictor (the names the tables give them), at the default point otherwise. " + _SEEDS,
    "predictor_error": "Distance between the Eve's estimated and true positions at the slots where the LSTM "
                       "predicted her (unseen, after her first sighting), over the stored evaluation episodes of "
                       "trained runs: the LSTM's prediction against the last observation held, at the same slots "
                       "(a paired comparison). Boxes: quartiles and median; whiskers: 1.5 times the "
                       "interquartile range (points beyond are not drawn); the mean is under each box.",
    "pareto": "Each method's total secrecy rate against total energy at each reward weighting it was run with "
              "(large markers: means over seeds, joined along its Pareto front; faint dots: single seeds). HV: "
              "the hypervolume against the scenario's shared reference point (pareto.md). The energy axis is "
              "zoomed on the data (the label says where it starts).",
    "upper_bound": "Each method's total reward on its runs' first evaluation episode, with fading off and the Eve "
                   "and vessel tracks known, as a percentage of that episode's offline upper bound (dashed: 100%): "
                   "the best optimum over warm starts from the heuristic's, greedy's, hover's, random policies' "
                   "and every method's own trajectories, one number for every method of the episode. Bars: mean "
                   "over seeds; whiskers: 95% t interval; black dots: single seeds; the number by a bar is its mean.",
    "layouts": "Total reward and total secrecy rate (clipped) of each algorithm run with per-agent actors "
               "(decentralised: each UAV acts on its own observation) and with one joint actor (centralised: "
               "on the global state), at the default point otherwise. " + _SEEDS,
}
"""How to read each figure, by file-name prefix; `caption` adds what is missing from one."""
PER_SCENARIO = ("fig04_05", "fig06_07", "fig08_09")
"""The figures drawn once per scenario (``<prefix>_<what>_<scenario>.png``)."""


class NoData(Exception):
    """A figure the runs have nothing for; the message says what it needs."""


def caption(name, notes=()):
    """The caption of the figure file `name`: how to read it (`READING`), then `notes`."""
    reading = next((text for prefix, text in READING.items() if name.startswith(prefix)), "")
    return " ".join([reading, *notes]).strip()


def plotted_interval(values, metric):
    """(mean, low, high) of a group's seed `values` as the figures draw it: the mean and the ends
    of its 95% t interval, the low end cut at 0 for a `NON_NEGATIVE` metric; low = high = mean for
    a single value (no interval)."""
    mean, half = mean_ci95(values)
    if math.isnan(half):
        return mean, mean, mean
    low, high = mean - half, mean + half
    if metric in NON_NEGATIVE:
        low = max(low, 0.0)
    return mean, low, high


def _nice_step(x):
    """The smallest of 1, 2, 2.5, 5 x 10^k that is at least `x` (> 0)."""
    power = 10.0 ** math.floor(math.log10(x))
    return next(m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * power >= x * (1 - 1e-9))


def zoomed_limits(low, high, lower_bound=0.0):
    """Axis limits (bottom, top) zoomed on data spanning [low, high]: a margin of a tenth of the
    span each side, rounded out to a round step, the bottom never below `lower_bound` (None: no
    bound)."""
    span = high - low
    if span <= 0:
        span = max(abs(high), 1.0) * 0.1
    step = _nice_step(span / 4)
    bottom = math.floor((low - 0.1 * span) / step) * step
    top = math.ceil((high + 0.1 * span) / step) * step
    if lower_bound is not None:
        bottom = max(bottom, lower_bound)
    return bottom, top


def _label(metric, unit=None):
    label, own = METRICS[metric]
    unit = own if unit is None else unit
    return f"{label} ({unit})" if unit else label


def _axis_start(value, unit):
    text = f"{value:,.0f}" if abs(value) >= 100 else f"{value:g}"
    return f"axis starts at {text} {unit}, not 0"


def _by_method(results):
    """[(method, [results])] in first-met order."""
    return _by_method_key(results, lambda r: r.method)


def _by_method_key(results, key):
    """[(key(result), [results])] in first-met order."""
    out = defaultdict(list)
    for r in results:
        out[key(r)].append(r)
    return list(out.items())


def _yerr(intervals):
    return np.array([[m - lo for m, lo, _ in intervals], [hi - m for m, _, hi in intervals]])


def _seed_dots(ax, x, values, scale=1.0, width=0.8):
    """Each seed's value as a small black dot, spread a little sideways around its bar at `x`."""
    for xi, vals in zip(x, values):
        offsets = np.linspace(-0.15, 0.15, len(vals)) * width if len(vals) > 1 else np.zeros(1)
        ax.scatter(xi + offsets, np.asarray(vals) * scale, s=9, color="black", alpha=0.75, zorder=4, linewidths=0)


def _annotate(ax, x, intervals, digits, values, scale=1.0):
    """The mean written beyond the whisker's end or the farthest seed dot, whichever is farther,
    so that no dot strikes the number through."""
    for xi, (mean, low, high), dots in zip(x, intervals, values):
        above = mean >= 0
        end = max([high, *dots]) if above else min([low, *dots])
        ax.annotate(f"{mean * scale:,.{digits}f}", (xi, end * scale),
                    xytext=(0, 3 if above else -3), textcoords="offset points", ha="center",
                    va="bottom" if above else "top", fontsize=7)


def _bars(ax, labels, members, metric, colour=None, value=None, x=None, width=0.8, label=None, ticks=True):
    """Bars of each group's mean, whiskers (`plotted_interval`), seed dots and the mean written by
    each bar; returns the intervals."""
    value = value or (lambda r: r.value(metric))
    values = [[value(r) for r in group] for group in members]
    intervals = [plotted_interval(v, metric) for v in values]
    x = np.arange(len(members)) if x is None else x
    ax.bar(x, [i[0] for i in intervals], width, yerr=_yerr(intervals), capsize=4, color=colour,
           edgecolor="black", linewidth=0.6, label=label, error_kw={"linewidth": 1.0})
    _seed_dots(ax, x, values, width=width)
    _annotate(ax, x, intervals, 0 if abs(np.mean([i[0] for i in intervals])) >= 1000 else 1, values)
    if ticks:
        ax.set_xticks(np.arange(len(labels)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(_label(metric))
        pad = max(0.0, (3 - len(labels)) * 0.4)  # a lone bar is not drawn the panel's whole width
        ax.set_xlim(-0.6 - pad, len(labels) - 0.4 + pad)
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.grid(axis="y", alpha=0.3)
    ax.margins(y=0.12)
    return intervals


def _points(ax, labels, members, metric, colour, scale=KJ_PER_J, unit="kJ"):
    """Means with whiskers and seed dots on an axis zoomed on the data (`zoomed_limits`), its
    label saying where it starts; returns the axis's bottom in `unit`."""
    values = [[r.value(metric) * scale for r in group] for group in members]
    intervals = [plotted_interval(v, metric) for v in values]
    x = np.arange(len(members))
    ax.errorbar(x, [i[0] for i in intervals], yerr=_yerr(intervals), fmt="o", markersize=7, color=colour,
                markeredgecolor="black", ecolor="black", capsize=4, linewidth=1.0, zorder=3)
    _seed_dots(ax, x, values)
    _annotate(ax, x, intervals, 1, values)
    low = min(min(i[1] for i in intervals), min(min(v) for v in values))
    high = max(max(i[2] for i in intervals), max(max(v) for v in values))
    bottom, top = zoomed_limits(low, high, 0.0 if metric in NON_NEGATIVE else None)
    ax.set_ylim(bottom, top)
    pad = max(0.0, (3 - len(members)) * 0.4)
    ax.set_xlim(-0.6 - pad, len(members) - 0.4 + pad)
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(_label(metric, unit) + (f"\n{_axis_start(bottom, unit)}" if bottom > 0 else ""))
    ax.grid(axis="y", alpha=0.3)
    return bottom


def _missing(present_algos, results, scenario, algos, what="bar"):
    """Notes naming each of `algos` without runs among `present_algos` (so without a `what` in the
    figure), and why: run elsewhere in the experiment but not here, or not in it at all."""
    absent = [a for a in algos if a not in present_algos]
    if not absent:
        return []
    anywhere = {r.run.algo for r in results}
    elsewhere = [method_label(a) for a in absent if a in anywhere]
    never = [method_label(a) for a in absent if a not in anywhere]
    notes = []
    if elsewhere:
        notes.append(f"No {what} for {', '.join(elsewhere)}: not run at {scenario}'s default point.")
    if never:
        notes.append(f"No {what} for {', '.join(never)}: not in this experiment.")
    return notes


def _steps_notes(runs):
    """A note saying which budget each trained method of `runs` was read at, where they differ."""
    note = steps_note(runs)
    return [f"Each learner at its own largest budget: {note}."] if note else []


def _seed_notes(named_groups):
    """Notes on groups with a single seed (no whisker) or fewer seeds than the most."""
    counts = {name: len({r.run.seed for r in runs}) for name, runs in named_groups}
    if not counts:
        return []
    most = max(counts.values())
    fewer = [f"{name} ({n})" for name, n in counts.items() if n < most]
    notes = []
    if fewer:
        notes.append(f"Fewer seeds than the {most} of the others: {', '.join(fewer)}"
                     + ("; one seed has no whisker." if any(n == 1 for n in counts.values()) else "."))
    elif most == 1:
        notes.append("One seed each: no whiskers.")
    return notes


def _cut_notes(labels, members, metric, value=None):
    """A note naming the groups whose 95% t interval of a NON_NEGATIVE metric reached below 0 and
    was cut there, with where it reached."""
    if metric not in NON_NEGATIVE:
        return []
    value = value or (lambda r: r.value(metric))
    cut = []
    for label, group in zip(labels, members):
        mean, half = mean_ci95([value(r) for r in group])
        if not math.isnan(half) and mean - half < 0:
            cut.append(f"{label} (to {mean - half:,.1f})")
    return [f"{_label(metric)}: whiskers cut at 0 where the t interval reached below it: {', '.join(cut)}."] \
        if cut else []


def _zero_notes(named_intervals, what):
    zero = [name for name, (mean, _, high) in named_intervals if mean == 0 and high == 0]
    return [f"{', '.join(zero)}: {what} 0 on every seed (a bar of height 0, not a missing one)."] if zero else []


def _reward_and_secrecy(panels, title, path):
    """One row per (scenario, [(label, runs)], notes): total reward bars beside total secrecy bars."""
    fig, axes = plt.subplots(len(panels), 2, figsize=(10, 4.2 * len(panels)), squeeze=False)
    notes = []
    for row, (scenario, bars, panel_notes) in zip(axes, panels):
        labels, members = zip(*bars)
        _bars(row[0], labels, members, "total_reward", "tab:green")
        secrecy = _bars(row[1], labels, members, "total_secrecy_rate", "tab:blue")
        row[0].set_title(f"{scenario}: {title}", fontsize=10)
        notes += [f"{scenario}: {n}" for n in panel_notes + _seed_notes(bars)
                  + _zero_notes(zip(labels, secrecy), "total secrecy rate")
                  + _cut_notes([label.replace("\n", " ") for label in labels], members, "total_secrecy_rate")]
    return _save(fig, path), notes


def _save(fig, path, layout=True):
    if layout:
        fig.tight_layout()
    write_figure(fig, path, dpi=DPI)
    plt.close(fig)
    return path


def _jamming_twin(result):
    """The method a non-jamming run is with the jammers on: "SAC-CVAE (update of 27b71ef)" for
    "SAC-CVAE, non-jamming (update of 27b71ef)", so that each is paired with its own settings."""
    return dataclasses.replace(result, run=dataclasses.replace(result.run, jamming=True)).method


def jamming_pairs(results, scenario):
    """[(method, jamming runs, non-jamming runs)] at `scenario`'s default point: each method run
    both ways, its jamming runs read at its non-jamming runs' budget (the same env steps both
    ways, whatever longer runs the method has with jamming on)."""
    pairs = []
    for twin, off in _by_method_key(default_point(results, scenario, False), _jamming_twin):
        on = [r for r in default_point(results, scenario, True, steps=off[0].run.steps) if r.method == twin]
        if on:
            pairs.append((twin, on, off))
    return pairs


def jamming_vs_nonjamming(results, out, multi_eve=False):
    """Fig. 3 (single-Eve scenarios: jamming's total secrecy, non-jamming's unclipped) or
    Fig. 11 (several Eves: the minimum over Eves of the unclipped total secrecy, both)."""
    panels, notes = [], []
    for scenario in scenarios_of(results):
        runs = [r for r in results if scenario_name(r.run) == scenario]
        if (runs[0].n_eves > 1) != multi_eve:
            continue
        pairs = jamming_pairs(results, scenario)
        if pairs:
            panels.append((scenario, pairs))
            budgets = sorted({r.run.steps for _, on, _ in pairs for r in on if r.run.trained})
            if budgets:
                notes.append(f"{scenario}: each method with jamming on and off at one budget, its non-jamming "
                             f"runs' ({' or '.join(f'{b:,}' for b in budgets)} env steps).")
            paired = {r.run.algo for _, on, _ in pairs for r in on}
            one_way = [method_label(a) for a in dict.fromkeys(r.run.algo for r in default_point(results, scenario, True))
                       if a not in paired and a in PAPER_METHODS]
            if one_way:
                notes.append(f"{scenario}: {', '.join(one_way)} not shown: run with jamming only.")
    if not panels:
        raise NoData(f"needs a {'multi' if multi_eve else 'single'}-Eve scenario run with jamming on and off "
                     "for the same algorithm")
    width = sum(max(4.5, 2.2 + 1.6 * len(pairs)) for _, pairs in panels)
    fig, axes = plt.subplots(1, len(panels), figsize=(width + 0.5, 4.6), squeeze=False)
    for ax, (scenario, pairs) in zip(axes[0], panels):
        width = 0.38
        names = [twin for twin, _, _ in pairs]
        for k, (name, colour) in enumerate((("jamming", "tab:blue"), ("non-jamming", "tab:grey"))):
            metric = ("min_total_secrecy_rate_unclipped" if multi_eve
                      else "total_secrecy_rate" if name == "jamming" else "total_secrecy_rate_unclipped")
            members = [pair[1 + k] for pair in pairs]
            clipped = "" if multi_eve else " (clipped)" if name == "jamming" else " (unclipped)"
            _bars(ax, names, members, metric, colour, x=np.arange(len(pairs)) + (k - 0.5) * width, width=width,
                  label=name + clipped, ticks=False)
            notes += [f"{scenario}, {name}: {n}" for n in
                      _seed_notes(list(zip(names, members))) + _cut_notes(names, members, metric)]
        ax.set_xticks(np.arange(len(pairs)), [textwrap.fill(n, 22) for n in names], fontsize=8)
        ax.set_xlim(-0.7, len(pairs) - 0.3)
        ax.set_ylabel("min total secrecy rate over Eves, unclipped (bit/s/Hz)" if multi_eve
                      else "total secrecy rate (bit/s/Hz)")
        ax.set_title(scenario)
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, frameon=False)
    name = "fig11_min_secrecy_multi_eve.png" if multi_eve else "fig03_jamming_vs_nonjamming.png"
    return [(_save(fig, out / name), notes)]


def objectives(results, out):
    """Figs. 4-5: total secrecy and total energy of every method at each scenario's default point."""
    drawn = []
    for scenario in scenarios_of(results):
        point = default_point(results, scenario, True)
        methods = _by_method(point)
        if not methods:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(max(10.0, 1.3 * len(methods) + 4.0), 4.6))
        labels, members = zip(*methods)
        secrecy = _bars(axes[0], labels, members, "total_secrecy_rate", "tab:blue")
        bottom = _points(axes[1], labels, members, "total_energy_j", "tab:orange")
        axes[0].set_title("total secrecy rate (higher is better)", fontsize=10)
        axes[1].set_title("total propulsion energy (lower is better)", fontsize=10)
        fig.suptitle(f"{scenario}: objectives by method")
        notes = _missing({r.run.algo for r in point}, results, scenario, PAPER_METHODS + FLOORS)
        notes += _steps_notes(point) + _seed_notes(methods) + _zero_notes(zip(labels, secrecy), "total secrecy rate")
        notes += _cut_notes(labels, members, "total_secrecy_rate") + _cut_notes(labels, members, "total_energy_j")
        if bottom > 0:
            notes.append(f"The energy axis starts at {bottom:g} kJ.")
        drawn.append((_save(fig, out / f"fig04_05_objectives_{scenario}.png"), notes))
    if not drawn:
        raise NoData("needs runs with jamming on")
    return drawn


def _curve(runs):
    """(env steps, mean, low, high) over `runs`' periodic evaluations, at the steps every seed has."""
    steps = sorted(set.intersection(*[{line["env_steps"] for line in r.curve} for r in runs]))
    table = np.array([[next(line["eval"]["total_reward"]["mean"] for line in r.curve if line["env_steps"] == s)
                       for s in steps] for r in runs]).reshape(len(runs), len(steps))
    return np.array(steps), table.mean(axis=0), table.min(axis=0), table.max(axis=0)


def convergence_panels(methods):
    """Figs. 6-7's panels from [(method, runs)] of trained methods with curves: [(title, [(method,
    runs)])], SAC-CVAE first in each, one panel per `CONVERGENCE_PANELS` group that has runs, then
    one for the trained methods no group names; and the groups left out for want of runs."""
    ours = [(m, rs) for m, rs in methods if rs[0].run.algo == "sac-cvae"]
    placed, panels, absent = set(), [], []
    for title, algos in CONVERGENCE_PANELS:
        theirs = [(m, rs) for m, rs in methods if rs[0].run.algo in algos]
        placed |= {m for m, _ in theirs}
        if theirs:
            panels.append((f"SAC-CVAE against {title}" if ours else title, ours + theirs))
        else:
            absent += algos
    mine = {m for m, _ in ours}
    others = [(m, rs) for m, rs in methods if m not in placed and m not in mine]
    if others:
        panels.append(("other methods", ours + others))
    if not panels and ours:
        panels.append(("SAC-CVAE", ours))
    return panels, absent


def convergence(results, out):
    """Figs. 6-7: the periodic evaluations' total reward against env steps, SAC-CVAE against each
    group of baselines in a panel of its own; the planners' test-seed total reward as lines."""
    drawn = []
    for scenario in scenarios_of(results):
        point = default_point(results, scenario, True)
        methods = [(m, rs) for m, rs in _by_method(point) if rs[0].run.trained and all(r.curve for r in rs)]
        if not methods:
            continue
        panels, absent = convergence_panels(methods)
        planners = [(m, rs) for m, rs in _by_method(point) if not rs[0].run.trained]
        colours, others = {}, iter(CURVE_COLOURS * len(methods))
        for m, rs in methods:
            colours[m] = OURS_COLOUR if rs[0].run.algo == "sac-cvae" and OURS_COLOUR not in colours.values() \
                else next(others)
        budgets = [r.run.steps for _, rs in methods for r in rs]
        spread = max(budgets) > LOG_STEPS_SPREAD * min(budgets)  # else the short runs' curves are squeezed flat
        fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels) + 0.6, 5.2), squeeze=False,
                                 sharey=True, sharex=spread)
        lines, bands = [np.mean([r.value("total_reward") for r in rs]) for _, rs in planners], []
        for ax, (title, members) in zip(axes[0], panels):
            for method, runs in members:
                steps, mean, low, high = _curve(runs)
                ax.plot(steps, mean, marker="o", markersize=3, color=colours[method],
                        label=f"{method} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
                ax.fill_between(steps, low, high, color=colours[method], alpha=0.15, linewidth=0)
                lines += [float(np.nanmin(mean)), float(np.nanmax(mean))]
                bands.append((method, float(np.nanmin(low)), float(np.nanmax(high))))
            for method, runs in planners:
                colour, style = METHODS[runs[0].run.algo].style
                ax.axhline(np.mean([r.value("total_reward") for r in runs]), color=colour, linestyle=style,
                           linewidth=1.2, label=f"{method} (planner, test seeds)")
            ax.set_xlabel("training (env steps" + (", log scale)" if spread else ")"))
            if spread:
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(NullFormatter())  # the decades only: minor labels collide
            else:
                ax.xaxis.set_major_formatter(THOUSANDS)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
        # the axis holds every mean curve and planner line; a band one seed's dip stretches past them
        # by more than half their range is cut at the axis, and the notes say so
        bottom, top = min(lines), max(lines)
        reach = 0.5 * (top - bottom or 1.0)
        low = max(bottom - reach, min([bottom] + [b for _, b, _ in bands]))
        high = min(top + reach, max([top] + [t for _, _, t in bands]))
        cut = [m for m, b, t in bands if b < low or t > high]
        axes[0][0].set_ylim(low - 0.05 * (high - low), high + 0.05 * (high - low))
        axes[0][0].set_ylabel("evaluation total reward (validation seeds)")
        fig.suptitle(f"{scenario}: convergence")
        notes = [f"The interval bands of {', '.join(dict.fromkeys(cut))} reach past the axis (a seed's dip) and are "
                 "cut at it."] if cut else []
        present = {r.run.algo for r in point}
        missing_curves = [m for m, rs in _by_method(point) if rs[0].run.trained and not all(r.curve for r in rs)]
        notes += _missing(present, results, scenario, ("sac-cvae", *absent), "curve")
        if missing_curves:
            notes.append(f"No curve for {', '.join(missing_curves)}: no training curve (metrics.jsonl) in every "
                         "seed's run.")
        notes += _missing(present, results, scenario, PLANNERS, "line")
        notes += _steps_notes(point) + _seed_notes(methods)
        drawn.append((_save(fig, out / f"fig06_07_convergence_{scenario}.png"), notes))
    if not drawn:
        raise NoData("needs trained runs with jamming on")
    return drawn


def trajectories(results, out):
    """Figs. 8-9: SAC-CVAE's first evaluation episode (its lowest seed), per scenario; the first
    trained method when SAC-CVAE was not run."""
    from ..viz.figure import episode_figure

    drawn = []
    for scenario in scenarios_of(results):
        runs = [r for r in default_point(results, scenario, True) if r.run.trained]
        runs.sort(key=lambda r: (r.run.algo != "sac-cvae", r.run.seed))
        folder = runs[0].folder / "episodes" if runs else None
        if folder is None or not folder.is_dir():
            continue
        episode = load_episodes(folder)[0]
        path = episode_figure(episode, out / f"fig08_09_trajectories_{scenario}.png",
                              title=f"{scenario}: {runs[0].method} after {runs[0].run.steps:,} env steps, run seed "
                                    f"{runs[0].run.seed}, episode seed "
                                    f"{episode.seed} (dot: start, cross: end, square: the vessel's end)")
        notes = [] if runs[0].run.algo == "sac-cvae" else \
            [f"SAC-CVAE has no stored episodes at {scenario}'s default point: {runs[0].method} is shown instead."]
        drawn.append((path, notes))
    if not drawn:
        raise NoData("needs a trained run with jamming on and its stored episodes")
    return drawn


def weights(results, out):
    """Fig. 10: total secrecy and total energy against w1 for every method run at 2+ weightings."""
    series = defaultdict(list)
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        if members[0].run.jamming:
            series[(scenario, method, steps)].append((w1, members))
    series = {k: sorted(v, key=lambda t: t[0]) for k, v in series.items() if len(v) >= 2}
    if not series:
        raise NoData("needs a method run at two or more reward weightings")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    every_w1 = sorted({p[0] for points in series.values() for p in points})
    dodge = 0.08 * (min(np.diff(every_w1)) if len(every_w1) > 1 else 0.1)
    spread = {"total_secrecy_rate": [], "total_energy_j": []}
    for k, ((scenario, method, steps), points) in enumerate(series.items()):
        shift = (k - (len(series) - 1) / 2) * dodge
        w1 = np.array([p[0] for p in points]) + shift
        for ax, metric, scale in zip(axes, ("total_secrecy_rate", "total_energy_j"), (1.0, KJ_PER_J)):
            intervals = [plotted_interval([m.value(metric) * scale for m in p[1]], metric) for p in points]
            ax.errorbar(w1, [i[0] for i in intervals], yerr=_yerr(intervals), marker="o", capsize=3,
                        label=f"{scenario}, {method}", color=CURVE_COLOURS[k % len(CURVE_COLOURS)]
                        if k else OURS_COLOUR)
            spread[metric] += [v for i in intervals for v in i[1:]]
    for ax, metric in zip(axes, ("total_secrecy_rate", "total_energy_j")):
        ax.set_xlabel("w1 (secrecy weight; w2 = 1 - w1)")
        ax.set_xticks(every_w1)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(_label("total_secrecy_rate"))
    axes[0].set_ylim(bottom=0.0)
    bottom, top = zoomed_limits(min(spread["total_energy_j"]), max(spread["total_energy_j"]))
    axes[1].set_ylim(bottom, top)
    axes[1].set_ylabel(_label("total_energy_j", "kJ") + (f"\n{_axis_start(bottom, 'kJ')}" if bottom > 0 else ""))
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=min(4, len(labels)), frameon=False)
    fig.suptitle("weight sensitivity")
    fig.tight_layout(rect=(0, 0.04 + 0.035 * math.ceil(len(labels) / 4), 1, 1))
    notes = [f"The energy axis starts at {bottom:g} kJ."] if bottom > 0 else []
    notes += _seed_notes([(f"{s}, {m}, w1 {w:g}", members) for (s, m, _), points in series.items()
                          for w, members in points])
    return [(_save(fig, out / "fig10_weights.png", layout=False), notes)]


def ablation(results, out):
    """The appendix ablation: SAC and SAC-CVAE with and without the LSTM predictor."""
    panels = []
    for scenario, named in _configurations(results):
        def variant(algo, predictor):
            return lambda budget: [r for r in default_point(results, scenario, True, predictor=predictor, steps=budget)
                                   if r.run.algo == algo and r.run.trained and r.named == named]

        chosen = {label: variant(*key) for key, label in ABLATION.items()}
        budget = shared_steps(results, scenario, chosen.values())
        variants, absent = [], []
        for label, runs_at in chosen.items():
            runs = runs_at(budget)
            (variants if runs else absent).append((label, runs) if runs else label)
        if len(variants) >= 2:
            panels.append((f"{scenario}, {budget:,} env steps{named}", variants,
                           [f"no bar for {', '.join(absent)}: not run at {budget:,} env steps."] if absent else []))
    if not panels:
        raise NoData("needs two or more of SAC / SAC-CVAE with and without the predictor (grid key predictor)")
    return [_reward_and_secrecy(panels, "ablation", out / "ablation.png")]


def predictor_errors(results):
    """({(scenario, 'LSTM' | 'last seen'): [errors in m]}, {scenario: (episodes, runs)}): paired, at
    the same slots: every slot of a stored evaluation episode of a trained run where the LSTM
    predicted the unseen Eve (after her first sighting), its prediction's error and the error of the
    last observation held instead."""
    errors, counted = defaultdict(list), defaultdict(lambda: [0, set()])
    for r in results:
        folder = r.folder / "episodes"
        if not r.run.trained or not folder.is_dir():
            continue
        for episode in load_episodes(folder):
            kind, estimate, truth = episode.eve_estimate_kind, episode.eve_estimate, episode.eve_pos
            held = last_observed(estimate, kind == OBSERVED)
            paired = (kind == PREDICTED) & np.isfinite(held).all(-1)
            if not paired.any():
                continue
            scenario = scenario_name(r.run)
            errors[(scenario, "LSTM")].extend(np.linalg.norm(estimate - truth, axis=-1)[paired].tolist())
            errors[(scenario, "last seen")].extend(np.linalg.norm(held - truth, axis=-1)[paired].tolist())
            counted[scenario][0] += 1
            counted[scenario][1].add(r.folder)
    return dict(errors), {s: (episodes, len(runs)) for s, (episodes, runs) in counted.items()}


def last_observed(estimate, observed):
    """[T, M, 3]: at each slot, each Eve's last observation before it (NaN before her first):
    what an estimator that holds the last sighting would say where the LSTM predicts."""
    slots = np.arange(len(observed))[:, None]
    latest = np.maximum.accumulate(np.where(observed, slots, -1), axis=0)  # the last sighting up to t
    before = np.vstack([np.full((1, observed.shape[1]), -1), latest[:-1]])  # strictly before t
    held = np.take_along_axis(estimate, np.maximum(before, 0)[..., None], axis=0)
    return np.where((before >= 0)[..., None], held, np.nan)


def predictor_error(results, out):
    errors, counted = predictor_errors(results)
    if not errors:
        raise NoData("needs the stored episodes of trained runs with the LSTM, at slots where it predicted")
    keys = sorted(errors)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(keys)), 4.4))
    ax.boxplot([errors[k] for k in keys], showfliers=False)
    ax.set_xticks(np.arange(1, len(keys) + 1),
                  [f"{s}\n{n}\nmean {np.mean(errors[(s, n)]):.2f} m\n{len(errors[(s, n)]):,} slots" for s, n in keys],
                  fontsize=8)
    ax.set_ylabel("Eve position error where unseen (m)")
    ax.set_title("Eve estimates: LSTM prediction against the last observation held", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    notes = [f"{s}: {episodes} stored episode{'s' * (episodes != 1)} of {runs} run{'s' * (runs != 1)}, "
             f"each box over the same {len(errors[(s, 'LSTM')]):,} slots." for s, (episodes, runs) in sorted(counted.items())]
    return [(_save(fig, out / "predictor_error.png"), notes)]


def pareto_figure(results, out, rows):
    if not rows:
        raise NoData("needs a method run at two or more reward weightings")
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6.5 * len(scenarios), 5.0), squeeze=False)
    notes = []
    for ax, scenario in zip(axes[0], scenarios):
        energies = []
        for k, row in enumerate(r for r in rows if r["scenario"] == scenario):
            colour = OURS_COLOUR if row["method"] == "SAC-CVAE" else CURVE_COLOURS[k % len(CURVE_COLOURS)]
            points = [(m.value("total_energy_j") * KJ_PER_J, m.value("total_secrecy_rate"))
                      for m in results if scenario_name(m.run) == scenario and m.method == row["method"]
                      and m.run.jamming and m.run.steps == row["steps"]]
            front = [(p["total_energy_j"] * KJ_PER_J, p["total_secrecy_rate"]) for p in row["front"]]
            ax.plot(*zip(*front), marker="o", markersize=7, color=colour,
                    label=f"{row['method']}: HV {row['hypervolume']:,.0f} (bit/s/Hz) J")
            ax.scatter(*zip(*points), color=colour, alpha=0.35, s=14)
            energies += [p[0] for p in points + front]
        bottom, top = zoomed_limits(min(energies), max(energies))
        ax.set_xlim(bottom, top)
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel(_label("total_energy_j", "kJ") + (f"; {_axis_start(bottom, 'kJ')}" if bottom > 0 else ""))
        ax.set_ylabel(_label("total_secrecy_rate"))
        ax.set_title(f"{scenario}: Pareto fronts over the weights", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
        dominated = [r["method"] for r in rows if r["scenario"] == scenario and len(r["front"]) < r["weightings"]]
        if dominated:
            notes.append(f"{scenario}: a weighting off the line is dominated by another of the same method "
                         f"({', '.join(dominated)}).")
    return [(_save(fig, out / "pareto.png"), notes)]


def upper_bound_gap(results, out):
    """The gap figure: each method's share of the offline upper bound of its episodes, one panel per
    scenario, one horizontal bar per method and budget (as the gap table's rows)."""
    bounded = [r for r in results if best_over_starts(r.upper_bound)]
    if not bounded:
        raise NoData("needs runs with an upper_bound.json of the best-over-warm-starts bound "
                     "(marjam.analysis.upper_bound; marjam report computes them)")
    scenarios = scenarios_of(bounded)
    rows = {scenario: [] for scenario in scenarios}
    for (scenario, method, _, _, steps), members in groups(bounded).items():
        rows[scenario].append((method + (f", {steps:,} env steps" if steps else ""), members))
    heights = [len(rows[s]) for s in scenarios]
    fig, axes = plt.subplots(len(scenarios), 1, figsize=(10.0, 0.3 * sum(heights) + 1.1 * len(scenarios)),
                             gridspec_kw={"height_ratios": heights}, squeeze=False)
    notes = []
    for ax, scenario in zip(axes[:, 0], scenarios):
        labels = [textwrap.shorten(name, 70, placeholder=" ...") for name, _ in rows[scenario]]
        values = [[100.0 * r.upper_bound["start"]["total_reward"] / r.upper_bound["total_reward"] for r in runs]
                  for _, runs in rows[scenario]]
        intervals = [plotted_interval(v, "percent_of_bound") for v in values]
        y = np.arange(len(labels))
        ax.barh(y, [i[0] for i in intervals], 0.7, xerr=_yerr(intervals), capsize=3, color="tab:blue",
                edgecolor="black", linewidth=0.6, error_kw={"linewidth": 1.0})
        for k, (v, (mean, _, high)) in enumerate(zip(values, intervals)):
            ax.scatter(v, np.full(len(v), k), s=8, color="black", zorder=3)
            ax.annotate(f"{mean:.0f}%", (max(high, max(v), 0.0), k), xytext=(4, 0), textcoords="offset points",
                        va="center", fontsize=7)
        ax.axvline(100.0, color="tab:red", linestyle="--", linewidth=1.2)
        ax.axvline(0.0, color="black", linewidth=0.6)
        ax.set_yticks(y, labels, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(min(0.0, min(min(v) for v in values) - 5.0), 112.0)
        ax.grid(axis="x", alpha=0.3)
        bounds = [r.upper_bound["total_reward"] for _, runs in rows[scenario] for r in runs]
        bound = f"{min(bounds):.1f}" if max(bounds) - min(bounds) < 0.05 else f"{min(bounds):.1f} to {max(bounds):.1f}"
        ax.set_title(f"{scenario}: share of the upper bound ({bound} total reward; dashed: 100%)", fontsize=10)
        at_point = dict.fromkeys(r.method for r in default_point(results, scenario, True))  # in table order
        unbounded = [m for m in at_point if m not in {r.method for _, runs in rows[scenario] for r in runs}]
        if unbounded:
            notes.append(f"{scenario}: no bar for {', '.join(unbounded)}: no upper bound computed for its runs.")
        notes += [f"{scenario}: {n}" for n in _seed_notes(rows[scenario])]
    axes[-1, 0].set_xlabel("total reward as % of the bound (first test episode, fading off, tracks known)")
    return [(_save(fig, out / "upper_bound.png"), notes)]


def _configurations(results):
    """(scenario, named configuration) pairs with trained runs (`RunResult.named`: "" for the
    defaults, " (paper preset)"): a figure comparing variants draws each configuration apart."""
    return list(dict.fromkeys((scenario_name(r.run), r.named) for r in results if r.run.trained))


def layouts(results, out):
    """Decentralised execution (per-agent actors, each UAV from its own observation) against
    centralised (one joint actor on the global state), same algorithm and budget."""
    panels = []
    for scenario, named in _configurations(results):
        pairs = []
        for algo in dict.fromkeys(r.run.algo for r in results if r.run.trained):
            def side(actor, algo=algo):
                return lambda budget: [r for r in default_point(results, scenario, True, actor=actor, steps=budget)
                                       if r.run.algo == algo and r.run.trained and r.named == named]

            layouts_at = [side(a) for a in ("per-agent", "joint")]
            budget = shared_steps(results, scenario, layouts_at)
            sides = [runs_at(budget) for runs_at in layouts_at]
            if all(sides):
                pairs += [(f"{method_label(algo)}\n{a}\n{budget:,} steps", s)
                          for a, s in zip(("per-agent", "joint"), sides)]
        if pairs:
            panels.append((f"{scenario}{named}", pairs, []))
    if not panels:
        raise NoData("needs an algorithm run with both actor layouts (grid key actors)")
    return [_reward_and_secrecy(panels, "per-agent vs joint actors", out / "layouts.png")]


def draw_all(results, out, pareto_rows=(), progress=True):
    """Every figure the runs have data for: ({file name: path}, {figure: why it was not drawn},
    {file name: caption}), the caption saying how to read the figure and what is missing from it."""
    figures = [("fig03", lambda: jamming_vs_nonjamming(results, out)),
               ("fig04_05", lambda: objectives(results, out)), ("fig06_07", lambda: convergence(results, out)),
               ("fig08_09", lambda: trajectories(results, out)), ("fig10", lambda: weights(results, out)),
               ("fig11", lambda: jamming_vs_nonjamming(results, out, multi_eve=True)),
               ("ablation", lambda: ablation(results, out)), ("predictor_error", lambda: predictor_error(results, out)),
               ("pareto", lambda: pareto_figure(results, out, pareto_rows)),
               ("upper_bound", lambda: upper_bound_gap(results, out)), ("layouts", lambda: layouts(results, out))]
    written, skipped, captions = {}, {}, {}
    for name, draw in tqdm(figures, desc="figures", unit="figure", disable=not progress, leave=False):
        try:
            for path, notes in draw():
                written[path.name] = path
                captions[path.name] = caption(path.name, notes)
        except NoData as why:
            skipped[name] = str(why)
    return written, skipped, captions


__all__ = ["NoData", "caption", "draw_all", "plotted_interval", "predictor_errors", "zoomed_limits"]
