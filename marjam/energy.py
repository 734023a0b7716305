"""Moved to `marjam.physics.energy`; this alias of the old import path is kept for one release."""

import sys

from .physics import energy as _moved

sys.modules[__name__] = _moved
