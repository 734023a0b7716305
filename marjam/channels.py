"""Moved to `marjam.physics.channels`; this alias of the old import path is kept for one release."""

import sys

from .physics import channels as _moved

sys.modules[__name__] = _moved
