"""Moved to `marjam.physics.reward`; this alias of the old import path is kept for one release."""

import sys

from .physics import reward as _moved

sys.modules[__name__] = _moved
