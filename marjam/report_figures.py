"""The report's figures, one PNG each, drawn from finished runs (`marjam.report.RunResult`).

Unless a figure is about the axis it varies, it shows each scenario's *default point*: the
scenario's own reward weights, the LSTM predictor on, the per-agent actors and the largest
training budget run (planners, which are not trained, beside them).  Bars and error bars are
means over seeds and their 95% t intervals (`marjam.report.mean_ci95`); bands on curves too.

============================== ==================================================================
file                           what
============================== ==================================================================
fig03_jamming_vs_nonjamming    total secrecy with jamming and without (unclipped), single-Eve
                               scenarios (paper Fig. 3)
fig04_05_objectives_<s>        total secrecy and total energy by method (Figs. 4-5)
fig06_07_convergence_<s>       evaluation total reward against env steps, by method (Figs. 6-7)
fig08_09_trajectories_<s>      SAC-CVAE's 3D trajectories and secrecy per slot (Figs. 8-9)
fig10_weights                  total secrecy and energy against w1 (w1 + w2 = 1) (Fig. 10)
fig11_min_secrecy_multi_eve    minimum total secrecy (unclipped) with and without jamming,
                               scenarios with several Eves (Fig. 11)
ablation                       SAC, SAC + LSTM, SAC + CVAE, SAC-CVAE (appendix)
predictor_error                Eve position error where the Eve was not seen: LSTM against the
                               last observation held (appendix)
pareto                         secrecy against energy over the weights, fronts and hypervolumes
upper_bound                    each method's total reward against the offline upper bound
layouts                        decentralised (per-agent) against centralised (joint) actors
============================== ==================================================================
"""

import math
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from .episodes import HELD, PREDICTED, load_episodes  # noqa: E402
from .evaluation import METRICS  # noqa: E402
from .report import (  # noqa: E402
    ALGO_LABELS,
    default_point,
    groups,
    mean_ci95,
    scenario_name,
    scenarios_of,
)

DPI = 110
ABLATION = {("sac", False): "SAC", ("sac", True): "SAC + LSTM", ("sac-cvae", False): "SAC + CVAE",
            ("sac-cvae", True): "SAC-CVAE"}


CAPTIONS = {
    "fig03": "Fig. 3: total secrecy rate, jamming against non-jamming (unclipped)",
    "fig04_05": "Figs. 4-5: objectives by method",
    "fig06_07": "Figs. 6-7: convergence",
    "fig08_09": "Figs. 8-9: SAC-CVAE's trajectories",
    "fig10": "Fig. 10: weight sensitivity",
    "fig11": "Fig. 11: minimum total secrecy rate with several Eves, jamming against non-jamming (unclipped)",
    "ablation": "Ablation: SAC, SAC + LSTM, SAC + CVAE, SAC-CVAE",
    "predictor_error": "The predictor's error where the Eve is unseen",
    "pareto": "Pareto fronts of secrecy against energy",
    "upper_bound": "Gap to the offline upper bound",
    "layouts": "Decentralised (per-agent) against centralised (joint) execution",
}
"""A caption per figure, by file-name prefix."""
PER_SCENARIO = ("fig04_05", "fig06_07", "fig08_09")
"""The figures drawn once per scenario (``<prefix>_<what>_<scenario>.png``)."""


class NoData(Exception):
    """A figure the runs have nothing for; the message says what it needs."""


def _label(metric):
    label, unit = METRICS[metric]
    return f"{label} ({unit})" if unit else label


def _ci(half):
    return 0.0 if math.isnan(half) else half


def _by_method(results):
    """[(method, [results])] in first-met order."""
    out = defaultdict(list)
    for r in results:
        out[r.method].append(r)
    return list(out.items())


def _bars(ax, labels, members, metric, colour=None, value=None):
    value = value or (lambda r: r.value(metric))
    stats = [mean_ci95([value(r) for r in group]) for group in members]
    x = np.arange(len(labels))
    ax.bar(x, [s[0] for s in stats], yerr=[_ci(s[1]) for s in stats], capsize=4, color=colour,
           edgecolor="black", linewidth=0.6)
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(_label(metric))
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.grid(axis="y", alpha=0.3)
    return stats


def _reward_and_secrecy(panels, title, path):
    """One row per (scenario, [(label, runs)]): total reward bars beside total secrecy bars."""
    fig, axes = plt.subplots(len(panels), 2, figsize=(10, 4.0 * len(panels)), squeeze=False)
    for row, (scenario, bars) in zip(axes, panels):
        labels, members = zip(*bars)
        _bars(row[0], labels, members, "total_reward", "tab:green")
        _bars(row[1], labels, members, "total_secrecy_rate", "tab:blue")
        row[0].set_title(f"{scenario}: {title}")
    return _save(fig, path)


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def jamming_vs_nonjamming(results, out, multi_eve=False):
    """Fig. 3 (single-Eve scenarios: jamming's total secrecy, non-jamming's unclipped) or
    Fig. 11 (several Eves: the minimum over Eves of the unclipped total secrecy, both)."""
    panels = []
    for scenario in scenarios_of(results):
        runs = [r for r in results if scenario_name(r.run) == scenario]
        if (runs[0].n_eves > 1) != multi_eve:
            continue
        jam, nojam = default_point(results, scenario, True), default_point(results, scenario, False)
        algos = [a for a in dict.fromkeys(r.run.algo for r in nojam) if any(r.run.algo == a for r in jam)]
        if algos:
            panels.append((scenario, algos, jam, nojam))
    if not panels:
        raise NoData(f"needs a {'multi' if multi_eve else 'single'}-Eve scenario run with jamming on and off "
                     "for the same algorithm")
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4.2), squeeze=False)
    for ax, (scenario, algos, jam, nojam) in zip(axes[0], panels):
        width = 0.38
        for k, (runs, name, colour) in enumerate(((jam, "jamming", "tab:blue"), (nojam, "non-jamming", "tab:grey"))):
            metric = ("min_total_secrecy_rate_unclipped" if multi_eve
                      else "total_secrecy_rate" if name == "jamming" else "total_secrecy_rate_unclipped")
            stats = [mean_ci95([r.value(metric) for r in runs if r.run.algo == a]) for a in algos]
            ax.bar(np.arange(len(algos)) + (k - 0.5) * width, [s[0] for s in stats], width,
                   yerr=[_ci(s[1]) for s in stats], capsize=4, color=colour, edgecolor="black", linewidth=0.6,
                   label=name + ("" if multi_eve or name == "jamming" else " (unclipped)"))
        ax.set_xticks(np.arange(len(algos)), [ALGO_LABELS.get(a, a) for a in algos], fontsize=8)
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_ylabel("min total secrecy rate over Eves, unclipped (bit/s/Hz)" if multi_eve
                      else "total secrecy rate (bit/s/Hz)")
        ax.set_title(scenario)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    name = "fig11_min_secrecy_multi_eve.png" if multi_eve else "fig03_jamming_vs_nonjamming.png"
    return [_save(fig, out / name)]


def objectives(results, out):
    """Figs. 4-5: total secrecy and total energy of every method at each scenario's default point."""
    paths = []
    for scenario in scenarios_of(results):
        methods = _by_method(default_point(results, scenario, True))
        if not methods:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        labels, members = zip(*methods)
        _bars(axes[0], labels, members, "total_secrecy_rate", "tab:blue")
        _bars(axes[1], labels, members, "total_energy_j", "tab:orange")
        fig.suptitle(f"{scenario}: objectives by method")
        paths.append(_save(fig, out / f"fig04_05_objectives_{scenario}.png"))
    if not paths:
        raise NoData("needs runs with jamming on")
    return paths


def convergence(results, out):
    """Figs. 6-7: the periodic evaluations' total reward against env steps, mean and 95% band."""
    paths = []
    for scenario in scenarios_of(results):
        methods = [(m, rs) for m, rs in _by_method(default_point(results, scenario, True)) if rs[0].curve]
        if not methods:
            continue
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        for method, runs in methods:
            steps = sorted(set.intersection(*[{line["env_steps"] for line in r.curve} for r in runs]))
            table = np.array([[next(line["eval"]["total_reward"]["mean"] for line in r.curve
                                    if line["env_steps"] == s) for s in steps] for r in runs])
            stats = [mean_ci95(table[:, i]) for i in range(len(steps))]
            mean = np.array([s[0] for s in stats])
            half = np.array([_ci(s[1]) for s in stats])
            (line,) = ax.plot(steps, mean, marker="o", markersize=3, label=f"{method} ({len(runs)} seeds)")
            ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("training budget (env steps)")
        ax.set_ylabel("evaluation total reward")
        ax.set_title(f"{scenario}: convergence")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / f"fig06_07_convergence_{scenario}.png"))
    if not paths:
        raise NoData("needs trained runs with jamming on")
    return paths


def trajectories(results, out):
    """Figs. 8-9: SAC-CVAE's first evaluation episode (its lowest seed), per scenario; the first
    trained method when SAC-CVAE was not run."""
    from .figures import episode_figure

    paths = []
    for scenario in scenarios_of(results):
        runs = [r for r in default_point(results, scenario, True) if r.run.trained]
        runs.sort(key=lambda r: (r.run.algo != "sac-cvae", r.run.seed))
        folder = runs[0].folder / "episodes" if runs else None
        if folder is None or not folder.is_dir():
            continue
        episode = load_episodes(folder)[0]
        paths.append(episode_figure(episode, out / f"fig08_09_trajectories_{scenario}.png",
                                    title=f"{scenario}: {runs[0].method}, run seed {runs[0].run.seed}, "
                                          f"episode seed {episode.seed}"))
    if not paths:
        raise NoData("needs a trained run with jamming on and its stored episodes")
    return paths


def weights(results, out):
    """Fig. 10: total secrecy and total energy against w1 for every method run at 2+ weightings."""
    curves = []
    for (scenario, method, w1, w2, steps), members in groups(results).items():
        if members[0].run.jamming:
            curves.append(((scenario, method, steps), w1, members))
    series = defaultdict(list)
    for key, w1, members in curves:
        series[key].append((w1, members))
    series = {k: sorted(v, key=lambda t: t[0]) for k, v in series.items() if len(v) >= 2}
    if not series:
        raise NoData("needs a method run at two or more reward weightings")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (scenario, method, steps), points in series.items():
        w1 = [p[0] for p in points]
        for ax, metric in zip(axes, ("total_secrecy_rate", "total_energy_j")):
            stats = [mean_ci95([m.value(metric) for m in p[1]]) for p in points]
            ax.errorbar(w1, [s[0] for s in stats], yerr=[_ci(s[1]) for s in stats], marker="o", capsize=3,
                        label=f"{scenario}, {method}")
    for ax, metric in zip(axes, ("total_secrecy_rate", "total_energy_j")):
        ax.set_xlabel("w1 (secrecy weight; w2 = 1 - w1 in the paper's sweep)")
        ax.set_ylabel(_label(metric))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("weight sensitivity")
    return [_save(fig, out / "fig10_weights.png")]


def ablation(results, out):
    """The appendix ablation: SAC and SAC-CVAE with and without the LSTM predictor."""
    panels = []
    for scenario in scenarios_of(results):
        variants = []
        for (algo, predictor), label in ABLATION.items():
            runs = [r for r in default_point(results, scenario, True, predictor=predictor)
                    if r.run.algo == algo and r.run.trained]
            if runs:
                variants.append((label, runs))
        if len(variants) >= 2:
            panels.append((scenario, variants))
    if not panels:
        raise NoData("needs two or more of SAC / SAC-CVAE with and without the predictor (grid key predictor)")
    return [_reward_and_secrecy(panels, "ablation", out / "ablation.png")]


def predictor_errors(results):
    """{(scenario, 'LSTM' | 'last seen'): [errors in m]} over the stored evaluation episodes of
    trained runs, at every slot where the Eve was not observed."""
    errors = defaultdict(list)
    for r in results:
        folder = r.folder / "episodes"
        if not r.run.trained or not folder.is_dir():
            continue
        for episode in load_episodes(folder):
            kind = episode.eve_estimate_kind
            gap = np.linalg.norm(episode.eve_estimate - episode.eve_pos, axis=-1)
            for code, name in ((PREDICTED, "LSTM"), (HELD, "last seen")):
                errors[(scenario_name(r.run), name)].extend(gap[kind == code].tolist())
    return {k: v for k, v in errors.items() if v}


def predictor_error(results, out):
    errors = predictor_errors(results)
    if not errors:
        raise NoData("needs trained runs' stored episodes with unobserved Eve slots")
    keys = sorted(errors)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(keys)), 4.2))
    ax.boxplot([errors[k] for k in keys], showfliers=False)
    ax.set_xticks(np.arange(1, len(keys) + 1),
                  [f"{s}\n{n}\nmean {np.mean(errors[(s, n)]):.2f} m" for s, n in keys], fontsize=8)
    ax.set_ylabel("Eve position error where unseen (m)")
    ax.set_title("Eve estimates: LSTM prediction against the last observation held")
    ax.grid(axis="y", alpha=0.3)
    return [_save(fig, out / "predictor_error.png")]


def pareto_figure(results, out, rows):
    if not rows:
        raise NoData("needs a method run at two or more reward weightings")
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6 * len(scenarios), 4.5), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios):
        for row in (r for r in rows if r["scenario"] == scenario):
            points = [(m.value("total_energy_j"), m.value("total_secrecy_rate"))
                      for m in results if scenario_name(m.run) == scenario and m.method == row["method"]]
            (line,) = ax.plot([p["total_energy_j"] for p in row["front"]],
                              [p["total_secrecy_rate"] for p in row["front"]], marker="o",
                              label=f"{row['method']}: HV {row['hypervolume']:,.0f}")
            ax.scatter(*zip(*points), color=line.get_color(), alpha=0.35, s=12)
        ax.set_xlabel(_label("total_energy_j"))
        ax.set_ylabel(_label("total_secrecy_rate"))
        ax.set_title(f"{scenario}: Pareto fronts over the weights (dots: single seeds)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return [_save(fig, out / "pareto.png")]


def upper_bound(results, out):
    bounded = [r for r in results if r.upper_bound is not None]
    if not bounded:
        raise NoData("needs runs with an upper_bound.json (marjam.upper_bound)")
    scenarios = scenarios_of(bounded)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6 * len(scenarios), 4.5), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios):
        methods = _by_method([r for r in bounded if scenario_name(r.run) == scenario])
        x = np.arange(len(methods))
        for k, (key, name, colour) in enumerate((("policy", "policy", "tab:blue"), ("bound", "upper bound", "tab:red"))):
            value = (lambda r: r.upper_bound["start"]["total_reward"]) if key == "policy" else \
                (lambda r: r.upper_bound["total_reward"])
            stats = [mean_ci95([value(r) for r in runs]) for _, runs in methods]
            ax.bar(x + (k - 0.5) * 0.38, [s[0] for s in stats], 0.38, yerr=[_ci(s[1]) for s in stats], capsize=3,
                   color=colour, edgecolor="black", linewidth=0.6, label=name)
        ax.set_xticks(x, [m for m, _ in methods], rotation=30, ha="right", fontsize=8)
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_ylabel("total reward, fading off, tracks known")
        ax.set_title(f"{scenario}: gap to the offline upper bound")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    return [_save(fig, out / "upper_bound.png")]


def layouts(results, out):
    """Decentralised execution (per-agent actors, each UAV from its own observation) against
    centralised (one joint actor on the global state), same algorithm and budget."""
    panels = []
    for scenario in scenarios_of(results):
        pairs = []
        for algo in dict.fromkeys(r.run.algo for r in results if r.run.trained):
            sides = [[r for r in default_point(results, scenario, True, actor=a) if r.run.algo == algo and r.run.trained]
                     for a in ("per-agent", "joint")]
            if all(sides):
                pairs += [(f"{ALGO_LABELS.get(algo, algo)}\n{a}", s) for a, s in zip(("per-agent", "joint"), sides)]
        if pairs:
            panels.append((scenario, pairs))
    if not panels:
        raise NoData("needs an algorithm run with both actor layouts (grid key actors)")
    return [_reward_and_secrecy(panels, "decentralised (per-agent) vs centralised (joint) execution",
                                out / "layouts.png")]


def draw_all(results, out, pareto_rows=(), progress=True):
    """Every figure the runs have data for; ({file name: path}, {figure: why it was not drawn})."""
    figures = [("fig03", lambda: jamming_vs_nonjamming(results, out)),
               ("fig04_05", lambda: objectives(results, out)), ("fig06_07", lambda: convergence(results, out)),
               ("fig08_09", lambda: trajectories(results, out)), ("fig10", lambda: weights(results, out)),
               ("fig11", lambda: jamming_vs_nonjamming(results, out, multi_eve=True)),
               ("ablation", lambda: ablation(results, out)), ("predictor_error", lambda: predictor_error(results, out)),
               ("pareto", lambda: pareto_figure(results, out, pareto_rows)),
               ("upper_bound", lambda: upper_bound(results, out)), ("layouts", lambda: layouts(results, out))]
    written, skipped = {}, {}
    for name, draw in tqdm(figures, desc="figures", unit="figure", disable=not progress, leave=False):
        try:
            for path in draw():
                written[path.name] = path
        except NoData as why:
            skipped[name] = str(why)
    return written, skipped


__all__ = ["NoData", "draw_all", "predictor_errors"]
