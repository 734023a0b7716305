"""Moved to `marjam.sim.layout`; this alias of the old import path is kept for one release."""

import sys

from .sim import layout as _moved

sys.modules[__name__] = _moved
