"""Moved to `marjam.physics.autograd`; this alias of the old import path is kept for one release."""

import sys

from .physics import autograd as _moved

sys.modules[__name__] = _moved
