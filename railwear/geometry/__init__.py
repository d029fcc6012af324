"""Stage 2, contact geometry: where a wheelset's wheels touch the rails.

For a wheel/rail profile pair in a track set-up (:class:`TrackSetup`),
:class:`WheelRailGeometry` evaluates the distance function between wheel and
rail and finds the contact points, the wheelset roll and its vertical shift
for batches of lateral shifts and yaw angles, on a Warp device (kernels in
``kernels/geometry.py``) or in numpy (``backend="numpy"``,
:mod:`railwear.geometry.reference`). :func:`delta_r` and
:func:`equivalent_conicity` give the rolling radius difference and the
equivalent conicity (EN 15302).

Modules: ``types`` (set-up, results, the prepared profile tables), ``prepare``
(one side's tables from its profiles), ``engine`` (:class:`WheelRailGeometry`:
one profile or a (left, right) pair per body), ``reference`` (the numpy mirror of the kernels),
``conicity``. The method: ``docs/theory/geometry.md``; frames, signs and
units: ``docs/design.md``.
"""

from __future__ import annotations

from .conicity import delta_r, equivalent_conicity
from .engine import WheelRailGeometry
from .types import ContactGeometry, DistanceFunction, GeometryTable, ProfileTables, TrackSetup

__all__ = [
    "TrackSetup",
    "ContactGeometry",
    "DistanceFunction",
    "GeometryTable",
    "ProfileTables",
    "WheelRailGeometry",
    "delta_r",
    "equivalent_conicity",
]
