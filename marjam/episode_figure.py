"""Static figures of stored episodes, for readers without a viewer (the paper's Figs. 8-9 style)."""

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or used
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import write_figure  # noqa: E402
from .palette import TOTAL, VESSEL, agent_colour, rgb01  # noqa: E402  (the rerun viewer's colours)

FIGURE_SIZE_IN = (12.0, 5.0)
DPI = 100


def _colour(name):
    return rgb01(agent_colour(name))


def episode_figure(episode, path, title=None):
    """Write a PNG of `episode` to `path`: on the left the 3D trajectories of every UAV and Eve and
    the vessel's track (start marked o, end x); on the right the secrecy rate per slot, total and
    per Eve.  FIGURE_SIZE_IN at DPI: 1200 x 500 pixels."""
    arrays = episode.arrays
    fig = plt.figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    tracks = [(agent, arrays["uav_pos"][:, u]) for u, agent in enumerate(episode.agents)]
    tracks += [(eve, arrays["eve_pos"][:, m]) for m, eve in enumerate(episode.eves)]
    for name, xyz in tracks:
        colour = _colour(name)
        ax.plot(*xyz.T, color=colour, label=name, linewidth=1.6, linestyle="-" if not name.startswith("eve") else "--")
        ax.scatter(*xyz[0], color=colour, marker="o", s=25)
        ax.scatter(*xyz[-1], color=colour, marker="x", s=35)
    mu = arrays["mu_pos"]
    ax.plot(*mu.T, color=rgb01(VESSEL), label="MU (vessel)", linewidth=2.2)
    ax.scatter(*mu[-1], color=rgb01(VESSEL), marker="s", s=30)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(-0.25, 1.0), fontsize=8)
    ax.set_title("trajectories")

    ax2 = fig.add_subplot(1, 2, 2)
    slots = np.arange(1, episode.slots + 1)
    ax2.plot(slots, arrays["secrecy"], color=rgb01(TOTAL), linewidth=2.0, label="secrecy rate (min over Eves)",
             zorder=3)
    if len(episode.eves) > 1:
        for m, eve in enumerate(episode.eves):
            ax2.plot(slots, arrays["secrecy_per_eve"][:, m], color=_colour(eve), linewidth=1.0, linestyle="--",
                     label=f"against {eve}")
    ax2.set_xlabel("slot")
    ax2.set_ylabel("secrecy rate (bit/s/Hz)")
    ax2.set_xlim(0, episode.slots + 1)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    total = float(np.sum(arrays["secrecy"]))
    ax2.set_title(f"total secrecy {total:.1f} bit/s/Hz, energy {float(np.sum(arrays['energy_j'])):,.0f} J, "
                  f"reward {float(np.sum(arrays['reward'])):.1f} (no unit)", fontsize=10)
    fig.suptitle(title or f"{episode.scenario.get('name', 'scenario')}, policy {episode.policy}, "
                 f"episode seed {episode.seed}")
    fig.tight_layout()
    write_figure(fig, path)
    plt.close(fig)
    return path
