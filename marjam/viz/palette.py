"""The colours of everything marjam draws: one palette for the rerun viewer and the static figures.

Colours are RGB (or RGBA) tuples of 0-255 integers; `rgb01` turns one into matplotlib's 0-1 floats.
Every hue is chosen to read both on the viewer's dark background and on a figure's white one:

- Alice green; the jammers (``bob_j``) orange, brown, peach and ochre, apart in lightness so that
  two lines in one plot tell apart; the Eves (``eve_m``) red, magenta, salmon and crimson;
- the vessel (the MU) gold: the complement of the sea's blue, so that it stands out on it;
- the Eve estimates by how they were made: observed this slot (cyan), predicted by the LSTM
  (violet), the last observation held (grey): hues no agent has;
- ``total``: sky blue, for a quantity of the whole team (total secrecy, energy, reward).
"""

from ..episodes import HELD, OBSERVED, PREDICTED

ALICE = (40, 170, 90)
JAMMERS = ((245, 130, 20), (175, 95, 35), (255, 185, 140), (215, 150, 60))
EVES = ((225, 40, 40), (235, 70, 200), (255, 140, 140), (165, 30, 45))
VESSEL = (255, 200, 0)
SEA = (20, 70, 140, 90)  # translucent: the vessel's hull below the waterline and the metre grid show through
TOTAL = (80, 160, 255)
ESTIMATES = {OBSERVED: (60, 220, 230), PREDICTED: (165, 90, 255), HELD: (150, 150, 150)}


def agent_colour(name):
    """RGB of an agent by name: ``alice``, ``bob_j``, ``eve_m`` or ``vessel`` (also ``mu``)."""
    if name == "alice":
        return ALICE
    if name in ("vessel", "mu", "MU"):
        return VESSEL
    role, index = name.split("_")
    shades = {"bob": JAMMERS, "eve": EVES}[role]
    return shades[int(index) % len(shades)]


def rgb01(colour):
    """A 0-255 RGB(A) tuple as matplotlib's 0-1 RGB floats (any alpha dropped)."""
    return tuple(c / 255.0 for c in colour[:3])
