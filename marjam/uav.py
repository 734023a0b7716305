"""Moved to `marjam.physics.uav`; this alias of the old import path is kept for one release."""

import sys

from .physics import uav as _moved

sys.modules[__name__] = _moved
