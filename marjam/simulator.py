"""Moved to `marjam.sim.simulator`; this alias of the old import path is kept for one release."""

import sys

from .sim import simulator as _moved

sys.modules[__name__] = _moved
