"""Moved to `marjam.physics.vessel`; this alias of the old import path is kept for one release."""

import sys

from .physics import vessel as _moved

sys.modules[__name__] = _moved
