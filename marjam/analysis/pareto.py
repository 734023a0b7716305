"""Pareto fronts of total secrecy rate (up) against total energy (down), and their hypervolume.

The indicator is pymoo's (`pymoo.indicators.hv.HV`), on the minimisation form
``(-secrecy, energy)``.  A scenario's methods share one reference point, so their
hypervolumes compare: 0 bit/s/Hz of secrecy (the worst a clipped secrecy rate can be) and
1.1 times the largest energy among the points compared.
"""

import numpy as np
from pymoo.indicators.hv import HV
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

REFERENCE_ENERGY_MARGIN = 1.1


def _minimised(points):
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack([-points[:, 0], points[:, 1]])


def pareto_front(points):
    """The non-dominated rows of `points` [P, 2] = (total secrecy rate bit/s/Hz, total energy J),
    sorted by energy."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    front = points[NonDominatedSorting().do(_minimised(points), only_non_dominated_front=True)]
    return front[np.argsort(front[:, 1])]


def reference_point(points):
    """(0 bit/s/Hz, 1.1 x the largest energy in `points`)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.array([0.0, REFERENCE_ENERGY_MARGIN * float(points[:, 1].max())])


def hypervolume(points, reference):
    """The area, in (bit/s/Hz) x J, that `points` (secrecy, energy) dominate up to `reference`
    (secrecy, energy); points on the wrong side of it add nothing."""
    return float(HV(ref_point=_minimised(reference)[0])(_minimised(points)))
