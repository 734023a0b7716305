"""Static figures of stored episodes, for readers without a viewer (the paper's Figs. 8-9 style).

`draw_episode` draws an episode as it stands after any slot on a figure from `episode_canvas`;
the PNG here is its last slot, and `marjam.viz.video` animates it slot by slot.  The axes'
limits are the whole episode's, so that every slot is drawn on the same axes.
"""

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or used
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..files import write_figure  # noqa: E402
from .palette import TOTAL, VESSEL, agent_colour, rgb01  # noqa: E402  (the rerun viewer's colours)

FIGURE_SIZE_IN = (12.0, 5.0)
DPI = 100
MARGIN = 0.05
"""Space around the data on every axis, as a share of its range (matplotlib's default margin)."""


def _colour(name):
    return rgb01(agent_colour(name))


def _padded(lo, hi, least=1.0):
    """[lo, hi] made at least `least` wide about its middle, then widened by MARGIN of that width
    on each side."""
    middle, half = (lo + hi) / 2, max(hi - lo, least) / 2 * (1 + 2 * MARGIN)
    return middle - half, middle + half


def episode_canvas(size_in=FIGURE_SIZE_IN, dpi=DPI):
    """A figure for `draw_episode`: its 3D trajectories axes on the left, its secrecy axes on the
    right.  FIGURE_SIZE_IN at DPI is 1200 x 500 pixels."""
    fig = plt.figure(figsize=size_in, dpi=dpi)
    fig.add_subplot(1, 2, 1, projection="3d")
    fig.add_subplot(1, 2, 2)
    return fig


def draw_episode(fig, episode, slot=None, title=None):
    """Draw `episode` on `fig` (from `episode_canvas`, whatever it held is cleared) as it stands
    after `slot` slots (1 .. N; None: the whole episode): on the left the 3D trajectories of every
    UAV and Eve and the vessel's track up to then (start marked o, the position after `slot` x,
    the vessel's a square); on the right the secrecy rate of slots 1 .. `slot`, total and per Eve,
    with the totals so far above it.  The axes span the whole episode whatever `slot` is.  The
    title is `title`, else the scenario, policy and seed, followed by "slot t of N" where `slot`
    is given."""
    arrays = episode.arrays
    n = episode.slots
    shown = n if slot is None else int(slot)
    if not 1 <= shown <= n:
        raise ValueError(f"slot {slot} is outside the episode's slots 1 .. {n}")
    ax, ax2 = fig.axes
    ax.cla()
    ax2.cla()

    tracks = [(agent, arrays["uav_pos"][:, u]) for u, agent in enumerate(episode.agents)]
    tracks += [(eve, arrays["eve_pos"][:, m]) for m, eve in enumerate(episode.eves)]
    for name, xyz in tracks:
        colour = _colour(name)
        now = xyz[:shown + 1]  # rows 0 .. slot: after the reset and after each slot so far
        ax.plot(*now.T, color=colour, label=name, linewidth=1.6, linestyle="-" if not name.startswith("eve") else "--")
        ax.scatter(*now[0], color=colour, marker="o", s=25)
        ax.scatter(*now[-1], color=colour, marker="x", s=35)
    mu = arrays["mu_pos"]
    ax.plot(*mu[:shown + 1].T, color=rgb01(VESSEL), label="MU (vessel)", linewidth=2.2)
    ax.scatter(*mu[shown], color=rgb01(VESSEL), marker="s", s=30)
    everything = np.concatenate([xyz for _, xyz in tracks] + [mu])
    ax.set_xlim(*_padded(everything[:, 0].min(), everything[:, 0].max()))
    ax.set_ylim(*_padded(everything[:, 1].min(), everything[:, 1].max()))
    ax.set_zlim(*_padded(everything[:, 2].min(), everything[:, 2].max()))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(-0.25, 1.0), fontsize=8)
    ax.set_title("trajectories")

    slots = np.arange(1, shown + 1)
    secrecy = arrays["secrecy"]
    ax2.plot(slots, secrecy[:shown], color=rgb01(TOTAL), linewidth=2.0, label="secrecy rate (min over Eves)",
             zorder=3)
    highest = float(np.max(secrecy))
    if len(episode.eves) > 1:
        for m, eve in enumerate(episode.eves):
            ax2.plot(slots, arrays["secrecy_per_eve"][:shown, m], color=_colour(eve), linewidth=1.0,
                     linestyle="--", label=f"against {eve}")
        highest = max(highest, float(np.max(arrays["secrecy_per_eve"])))
    ax2.set_xlabel("slot")
    ax2.set_ylabel("secrecy rate (bit/s/Hz)")
    ax2.set_xlim(0, n + 1)
    ax2.set_ylim(*_padded(0.0, highest, least=0.1))
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    total = float(np.sum(secrecy[:shown]))
    energy, reward = float(np.sum(arrays["energy_j"][:shown])), float(np.sum(arrays["reward"][:shown]))
    ax2.set_title(f"total secrecy {total:.1f} bit/s/Hz, energy {energy:,.0f} J, reward {reward:.1f} (no unit)",
                  fontsize=10)
    heading = title or f"{episode.scenario.get('name', 'scenario')}, policy {episode.policy}, " \
                       f"episode seed {episode.seed}"
    if slot is not None:
        slot_s = float(episode.scenario.get("time", {}).get("slot_s", 1.0))
        heading += f", slot {shown} of {n} ({shown * slot_s:g} s)"
    fig.suptitle(heading)
    return fig


def episode_figure(episode, path, title=None):
    """Write a PNG of `episode` to `path`: `draw_episode` of the whole episode, FIGURE_SIZE_IN at
    DPI: 1200 x 500 pixels."""
    fig = episode_canvas()
    draw_episode(fig, episode, title=title)
    fig.tight_layout()
    write_figure(fig, path)
    plt.close(fig)
    return path
