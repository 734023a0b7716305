"""Moved to `marjam.sim.kernel`; this alias of the old import path is kept for one release."""

import sys

from .sim import kernel as _moved

sys.modules[__name__] = _moved
