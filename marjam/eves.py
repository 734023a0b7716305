"""Moved to `marjam.physics.eves`; this alias of the old import path is kept for one release."""

import sys

from .physics import eves as _moved

sys.modules[__name__] = _moved
