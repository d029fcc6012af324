"""Wheel-rail contact geometry of a wheelset on straight track: the engine.

The distance function between wheel and rail is evaluated over the whole
wheel-profile grid for a batch of wheelset positions, both wheels at once,
by the Warp kernels of ``kernels/geometry.py`` (``backend="warp"``), or by
the same computation in vectorised numpy (``backend="numpy"``,
:mod:`railwear.geometry.reference`, kept as the reference and the benchmark
baseline). Both read one frozen :class:`~railwear.geometry.types.ProfileTables`
that the engine prepares once from the profiles. The method in full:
``docs/theory/geometry.md``; frames and signs: ``docs/design.md``.

Frames and set-up
-----------------
Track frame: x forward, y to the right, z down. Wheel 0 = left, 1 = right.
Each side has its own wheel and rail profile (one profile for both sides, or a
(left, right) pair that may differ, e.g. worn differently in curves); every
profile is given in the usual right-hand frame (flange and gauge side toward
y < 0) and the left wheel/rail pair is mirrored into place (y -> -y). The
right rail is the rail profile (uninclined head, origin at its top, z up,
y < 0 on the gauge side) turned about its top point by the inclination
``atan(TrackSetup.rail_inclination)`` toward the track centre and shifted
laterally so that its gauge point (``gauge_depth`` below its highest point,
gauge side; or ``rail_gauge_point``) lies at y = gauge/2; its top point (the
profile origin) lies at z = 0. The right wheel is the wheel profile (y < 0
toward the flange, z = increase of radius) with its flange back (the
profile's smallest y, e.g. -70 mm for S1002) at y = flange_back_spacing/2
from the wheelset centre, i.e. the tape circle at body lateral coordinate
``e_tape = flange_back_spacing/2 - y_flange_back`` (0.750 m for S1002).
The left wheel and rail are their own profiles placed in the same way and
mirrored; a mirrored position (y, yaw, roll -> -y, -yaw, -roll) with the two
sides' profiles swapped gives the mirrored result bit for bit.

Wheelset position
-----------------
``y`` [m] lateral shift of the axle centre (positive to the right), ``yaw``
[rad] about +z (positive turns the nose +x to the right), ``roll`` [rad]
about +x in the yawed frame (positive LOWERS the right wheel), ``dz`` [m]
vertical shift of the axle centre, positive down, measured from its height
in the centred position (y = 0, yaw = 0, both wheels touching), so
``dz(0, 0) = 0``. A point at angle theta on the circle of a wheel station of
radius R at body lateral coordinate eta lies at (axle centre height -r0 + dz_abs)::

    X = R sin(theta) cos(yaw) - (eta cos(roll) - R cos(theta) sin(roll)) sin(yaw)
    Y = y + R sin(theta) sin(yaw) + (eta cos(roll) - R cos(theta) sin(roll)) cos(yaw)
    Z = -r0 + dz_abs + eta sin(roll) + R cos(theta) cos(roll)

Distance function and 3D yaw
----------------------------
For each wheel-profile grid station (a circle) the kernels find the point of
the circle closest to the rail in the vertical direction,
``g = min_theta [Zr(Y) - Z]``, by Newton's method on dg/dtheta = 0 started at
the circle's lowest point (falling back to the closed-form lowest point of
the circle tilted by the local rail slope, ``tan(theta) = -a/b``,
``a = m sin(yaw)``, ``b = m sin(roll) cos(yaw) + cos(roll)``, ``m = dZr/dY``,
where the gap is not convex in theta). With yaw the contact point leaves the
axle plane (``x_contact = R sin(theta)``). The rail height ``Zr(Y)`` is a C1
cubic Hermite interpolant of the inclined rail (exact nodes and slopes) on a
uniform lateral grid of spacing ``grid/2``; the parts of the rail where it is
not a graph over y (overhangs) are cut off.

Contact points
--------------
The gap is the VERTICAL (track z) distance. Contact points are the local
minima of the gap over the wheel grid (two neighbouring minima separated by a
rise smaller than ``prominence`` count as one); every local minimum within
``separation`` of the smallest is reported, so tread and flange contact
appear together where both exist, and the jumps of the contact point are
kept. Each grid minimum is refined to sub-grid accuracy by solving
d(gap)/ds = 0 on the cubic Hermite interpolant of the wheel profile (grid
points and exact unit tangents) within one grid step on either side (regula
falsi); positions converge as O(grid^4) for smooth profiles.

Wheelset constraint
-------------------
``roll=True``: rigid wheels and rails, both wheels touch: for each (y, yaw) the
roll is found such that the smallest gaps of the two wheels are equal
(safeguarded Newton iteration on the batch, one kernel launch per iteration
for all cases, the converged ones skipped, bracket +-0.05 rad, derivative
from the envelope theorem), then corrected with the sub-grid gaps; ``dz``
follows from the common gap. On the CPU the large launches are cut into
contiguous parts run on all cores (the same result bit for bit).
``roll=False``: the wheelset is held level (the EN 15302 reference set-up):
``dz`` makes the smaller of the two wheels' smallest gaps zero; the other
wheel may have a clearance (``ContactGeometry.clearance``) and its rolling
radius is taken at its own closest point.
"""

from __future__ import annotations

import numpy as np

from .._warp import get_device, launch_parts, run_parts, warp
from ..errors import ConvergenceError, GeometryError, NoContactError, ParameterError
from . import reference as ref
from .prepare import _prepare_rail, _prepare_wheel
from .types import (
    _BIG,
    _CAND,
    _CHUNK,
    _MAX_IT,
    _PHI_MAX,
    _SLOT_FIELDS,
    _TOL_GRID,
    _Y_MAX,
    _YAW_MAX,
    ContactGeometry,
    DistanceFunction,
    GeometryTable,
    ProfileTables,
    TrackSetup,
)

__all__ = ["WheelRailGeometry"]

_BACKENDS = ("warp", "numpy")

#: Least station evaluations (the gap of one wheel station at one position, some 60 ns on a
#: CPU core) in each part of a CPU launch that :func:`_launch_rows` splits over the cores
#: (:func:`railwear._warp.launch_parts`); every thread is independent, so the parts' results
#: are those of one launch, bit for bit
_PART_EVALS = 16384


def _launch_rows(kernel, dim, inputs, dev, evals_per_row, cores=None):
    """Launch ``kernel`` over ``dim`` on ``dev``, on the CPU cut along the first axis into parts
    launched side by side (each part at least :data:`_PART_EVALS` station evaluations, up to
    ``cores`` parts, default all cores; one launch on CUDA). The kernel's last argument is the
    offset of its first-axis thread index, appended here to ``inputs``."""
    wp = warp()
    dim = tuple(int(d) for d in dim)
    min_part = -(-_PART_EVALS // max(int(evals_per_row), 1))

    def part(i0, i1):
        wp.launch(kernel, dim=(i1 - i0, *dim[1:]), device=dev, inputs=[*inputs, i0])

    run_parts(part, launch_parts(dim[0], dev, min_part, cores=cores))


# ---------------------------------------------------------------------------
# the geometry engine
# ---------------------------------------------------------------------------


class WheelRailGeometry:
    """Contact geometry of a wheel/rail profile pair in a track set-up.

    Parameters
    ----------
    wheel, rail : railwear.profiles.Profile or (Profile, Profile)
        Wheel (kind "wheel") and rail (kind "rail") profiles in their own
        frames (railwear.profiles): one profile for both sides, or a pair
        ``(left, right)`` when the sides differ. Every profile is given in the
        right-hand frame (flange and gauge side toward y < 0); the left one is
        mirrored into place.
    setup : TrackSetup, optional
        Track set-up (default ``TrackSetup()``).
    grid : float
        Arc-length spacing [m] of the wheel grid (the rail is tabulated at
        grid/2 laterally). Default 1e-4 (0.1 mm).
    separation : float
        Contacts within this vertical gap [m] above a wheel's smallest gap
        are reported (default 1e-4).
    max_contacts : int
        Contact slots per wheel K (default 3).
    prominence : float
        Two neighbouring grid minima whose separating maximum rises less than
        this [m] above the higher one count as one contact (default 1e-6).
    device : str or None
        Warp device of this object's kernel launches ("cpu", "cuda:0"; None:
        Warp's default device), resolved once here and kept as
        :attr:`device` (a device name).

    Attributes
    ----------
    device : str
        Name of the Warp device the ``"warp"`` backend runs on.
    wheel, rail : Profile
        The right side's profiles (the one profile when both sides share it).
    wheels, rails : (Profile, Profile)
        The (left, right) profiles.
    tables : ProfileTables
        The prepared wheel grid and rail table of the right side (frozen).
    side_tables : (ProfileTables, ProfileTables)
        The (left, right) tables read by both backends (one object twice when
        the sides share their profiles).
    symmetric : bool
        True when both sides have the same wheel and the same rail profile.

    The module docstring states the frames, the yaw method and the roll
    constraint.
    """

    def __init__(self, wheel, rail, setup=None, *, grid=1e-4, separation=1e-4, max_contacts=3,
                 prominence=1e-6, device=None):
        setup = TrackSetup() if setup is None else setup
        if not isinstance(setup, TrackSetup):
            raise ParameterError(f"setup must be a TrackSetup, got {type(setup).__name__}")
        wheels = _side_pair(wheel, "wheel")
        rails = _side_pair(rail, "rail")
        grid = float(grid)
        if not (np.isfinite(grid) and 1e-6 <= grid <= 2e-3):
            raise ParameterError(f"grid = {grid} m must lie in [1e-6, 2e-3] m (e.g. 1e-4)")
        if not (np.isfinite(separation) and 0.0 <= separation < 0.01):
            raise ParameterError(f"separation = {separation} m must lie in [0, 0.01) m (e.g. 1e-4)")
        if int(max_contacts) != max_contacts or not 1 <= max_contacts <= _CAND:
            raise ParameterError(f"max_contacts must be an integer in [1, {_CAND}], got {max_contacts!r}")
        if not (np.isfinite(prominence) and prominence >= 0.0):
            raise ParameterError(f"prominence = {prominence} m must be >= 0")
        self.wheels, self.rails = wheels, rails
        self.wheel, self.rail = wheels[1], rails[1]
        self.symmetric = wheels[0] is wheels[1] and rails[0] is rails[1]
        self.setup = setup
        self.grid = grid
        self.separation = float(separation)
        self.max_contacts = int(max_contacts)
        self.prominence = float(prominence)
        self.device = str(get_device(device))
        made = {}
        for w in (0, 1):
            key = (id(wheels[w]), id(rails[w]))
            if key not in made:
                made[key] = ProfileTables(r0=float(setup.r0), **_prepare_wheel(wheels[w], setup, grid),
                                          **_prepare_rail(rails[w], setup, grid), separation=self.separation,
                                          prominence=self.prominence, max_contacts=self.max_contacts)
        self.side_tables = tuple(made[(id(wheels[w]), id(rails[w]))] for w in (0, 1))
        self.tables = self.side_tables[1]
        self._dev = {}
        self._dz_ref = {}
        # the profiles must meet in the centred position
        self._dz_reference("numpy", None)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_dev"] = {}  # device arrays are rebuilt on first use
        return state

    @property
    def n_stations(self) -> int:
        """Number of wheel grid stations (the larger of the two sides')."""
        return max(t.n_stations for t in self.side_tables)

    @property
    def e_tape(self) -> float:
        """Body lateral coordinate [m] of the right wheel profile's origin (tape circle)."""
        return self.tables.e_tape

    @property
    def e_tapes(self) -> tuple:
        """(left, right) body lateral coordinates [m] of the wheel profiles' origins (mirrored frame)."""
        return tuple(t.e_tape for t in self.side_tables)

    @property
    def y_rail_offset(self) -> float:
        """Lateral shift [m] of the right rail profile's origin from the track centre."""
        return self.tables.y_rail_offset

    def dz_reference(self, backend="warp") -> float:
        """Absolute vertical shift [m] of the axle centre in the centred position (y = 0, yaw = 0,
        level, touching) from its height -r0; ``dz`` of the results is measured from it."""
        return self._dz_reference(backend, self.device)

    # -- raw engine -----------------------------------------------------------

    def _device_data(self, dev):
        """The two sides' tables stacked in one ``Sides`` struct on device ``dev`` (cached)."""
        key = str(dev)
        if key not in self._dev:
            wp = warp()
            from ..kernels import geometry as K

            tl, tr = self.side_tables
            ns = max(tl.n_stations, tr.n_stations)
            nr = max(tl.r_z.size, tr.r_z.size)

            def f(name, n):  # (2, n), each side padded with its last entry
                a = [np.pad(np.asarray(getattr(t, name), np.float64), (0, n - getattr(t, name).size), mode="edge")
                     for t in (tl, tr)]
                return wp.array(np.ascontiguousarray(np.stack(a)), dtype=wp.float64, device=dev)

            S = K.Sides()
            S.w_n = wp.array(np.array([tl.n_stations, tr.n_stations], np.int32), dtype=int, device=dev)
            S.w_h = wp.array(np.array([tl.h, tr.h]), dtype=wp.float64, device=dev)
            S.w_e = wp.array(np.array([tl.e_tape, tr.e_tape]), dtype=wp.float64, device=dev)
            for attr, name in (("eta", "w_eta"), ("wy", "w_y"), ("wz", "w_z"), ("wty", "w_ty"), ("wtz", "w_tz"),
                               ("w_curv", "w_curv")):
                setattr(S, attr, f(name, ns))
            S.r_n = wp.array(np.array([tl.r_z.size, tr.r_z.size], np.int32), dtype=int, device=dev)
            S.r_y0 = wp.array(np.array([tl.r_y0, tr.r_y0]), dtype=wp.float64, device=dev)
            S.hr = float(tr.r_hr)
            for attr, name in (("rz", "r_z"), ("rm", "r_m"), ("r_s", "r_s"), ("r_dsdY", "r_dsdY"),
                               ("r_yp", "r_yprof"), ("r_dydY", "r_dydY"), ("r_curv", "r_curv")):
                setattr(S, attr, f(name, nr))
            self._dev[key] = dict(S=S, ns=ns)
        return self._dev[key]

    def _raw(self, ty, psi, roll, backend, device, cores=None):
        if backend == "warp":
            return self._raw_warp(ty, psi, roll, device, cores)
        if backend == "numpy":
            return ref.solve_raw(self.side_tables, ty, psi, roll)
        raise ParameterError(f"backend must be 'warp' or 'numpy', got {backend!r}")

    def _raw_warp(self, ty, psi, roll, device, cores=None):
        """The kernels' raw output at (n,) positions; ``cores``: most parts of a CPU launch
        (default all cores, :func:`_launch_rows`)."""
        wp = warp()
        from ..kernels import geometry as K

        dev = get_device(device)
        d = self._device_data(dev)
        S = d["S"]
        t = self.tables
        n = ty.size
        ncw = 2 * n
        ns = d["ns"]
        nch = (ns + _CHUNK - 1) // _CHUNK
        r0 = float(t.r0)
        f64 = lambda a: wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=wp.float64, device=dev)  # noqa: E731
        ty_d, psi_d = f64(ty), f64(psi)
        phi_d = wp.zeros(n, dtype=wp.float64, device=dev)
        lo_d = f64(np.full(n, -_PHI_MAX))
        hi_d = f64(np.full(n, _PHI_MAX))
        done_d = wp.zeros(n, dtype=wp.int32, device=dev)
        pmin = wp.zeros((ncw, nch), dtype=wp.float64, device=dev)
        parg = wp.zeros((ncw, nch), dtype=wp.int32, device=dev)
        gmin = wp.zeros((n, 2), dtype=wp.float64, device=dev)
        amin = wp.zeros((n, 2), dtype=wp.int32, device=dev)
        fres = wp.zeros(n, dtype=wp.float64, device=dev)
        n_open = wp.zeros(1, dtype=wp.int32, device=dev)
        for _ in range(_MAX_IT):
            n_open.zero_()
            _launch_rows(K.chunk_min, (ncw, nch), [ty_d, psi_d, phi_d, S, r0, _CHUNK, done_d, pmin, parg], dev, ns,
                         cores)
            wp.launch(K.roll_update, dim=n, device=dev,
                      inputs=[ty_d, psi_d, S, r0, pmin, parg, int(roll), _TOL_GRID,
                              phi_d, lo_d, hi_d, done_d, gmin, amin, fres, n_open])
            if not roll or int(n_open.numpy()[0]) == 0:
                break
        else:
            raise ConvergenceError(f"roll iteration did not converge in {_MAX_IT} steps")
        if roll:
            out1 = wp.zeros((ncw, 1, 9), dtype=wp.float64, device=dev)
            idx1 = amin.reshape((ncw, 1))
            for _ in range(3):
                wp.launch(K.refine, dim=(ncw, 1), device=dev, inputs=[ty_d, psi_d, phi_d, idx1, S, r0, out1])
                wp.launch(K.roll_correct, dim=n, device=dev, inputs=[out1, phi_d])
        gap = wp.empty((ns, ncw), dtype=wp.float64, device=dev)
        dummy = wp.empty((1, 1), dtype=wp.float64, device=dev)
        _launch_rows(K.gap_grid, (ns, ncw), [ty_d, psi_d, phi_d, S, r0, 0, gap, dummy, dummy], dev, ncw, cores)
        cand = wp.empty((ncw, _CAND), dtype=wp.int32, device=dev)
        _launch_rows(K.find_minima, (ncw,), [gap, S.w_n, t.cand_threshold, t.prominence, cand], dev, ns, cores)
        out = wp.zeros((ncw, _CAND, 9), dtype=wp.float64, device=dev)
        wp.launch(K.refine, dim=(ncw, _CAND), device=dev, inputs=[ty_d, psi_d, phi_d, cand, S, r0, out])
        nf = len(_SLOT_FIELDS)
        nk = t.max_contacts
        res = wp.empty((nf, ncw, nk), dtype=wp.float64, device=dev)
        val = wp.empty((ncw, nk), dtype=wp.int32, device=dev)
        chk = wp.empty((ncw, 3), dtype=wp.float64, device=dev)
        wp.launch(K.assemble, dim=ncw, device=dev,
                  inputs=[cand, out, t.separation, r0, S, res, val, chk])
        fields = res.numpy().reshape(nf, n, 2, nk)
        return dict(phi=phi_d.numpy(), fres=fres.numpy(), chk=chk.numpy().reshape(n, 2, 3),
                    fields={name: fields[i] for i, name in enumerate(_SLOT_FIELDS)},
                    valid=val.numpy().reshape(n, 2, nk).astype(bool))

    def _dz_reference(self, backend, device):
        key = backend if backend == "numpy" else str(get_device(device))
        if key not in self._dz_ref:
            raw = self._raw(np.zeros(1), np.zeros(1), False, backend, device)
            _check(raw, np.zeros(1), np.zeros(1))
            self._dz_ref[key] = float(np.min(raw["chk"][0, :, 2]))
        return self._dz_ref[key]

    # -- public API -----------------------------------------------------------

    def solve(self, y, yaw=0.0, *, roll=True, backend="warp") -> ContactGeometry:
        """Contact geometry at wheelset positions (y [m], yaw [rad]), batched.

        ``y`` and ``yaw`` broadcast to (n,). ``roll=True`` solves the wheelset
        roll and vertical shift with both wheels touching; ``roll=False``
        holds the wheelset level (module docstring). ``backend="numpy"`` runs
        the vectorised numpy implementation of the same computation
        (:mod:`railwear.geometry.reference`); ``"warp"`` the kernels on
        :attr:`device`. Raises NoContactError naming the position where the
        wheel cannot touch the rail.
        """
        return self._solve(y, yaw, roll, backend, self.device)

    def _solve(self, y, yaw, roll, backend, device) -> ContactGeometry:
        y, yaw = _inputs(y, yaw)
        raw = self._raw(y, yaw, bool(roll), backend, device)
        _check(raw, y, yaw)
        if roll:
            F = raw["fres"]
            if np.any(np.abs(F) > 1e-8):
                c = int(np.argmax(np.abs(F)))
                raise NoContactError(
                    f"at lateral shift y = {y[c] * 1e3:.4g} mm, yaw = {yaw[c] * 1e3:.4g} mrad no roll angle within "
                    f"+-{_PHI_MAX} rad lets both wheels touch their rails (gap difference {F[c]:.3g} m)")
        dz_ref = self._dz_reference(backend, device)
        return _assemble(raw, y, yaw, bool(roll), dz_ref)

    def table(self, y, yaw=(0.0,), *, roll=True, backend="warp") -> GeometryTable:
        """Contact geometry over the grid y [m] x yaw [rad] (1-D increasing arrays) in one batched call."""
        yg = np.atleast_1d(np.asarray(y, dtype=np.float64)).ravel()
        ag = np.atleast_1d(np.asarray(yaw, dtype=np.float64)).ravel()
        for name, g in (("y", yg), ("yaw", ag)):
            if g.size > 1 and np.any(np.diff(g) <= 0):
                raise GeometryError(f"table: {name} must be strictly increasing")
        Y, A = np.meshgrid(yg, ag, indexing="ij")
        res = self.solve(Y.ravel(), A.ravel(), roll=roll, backend=backend)
        return GeometryTable(y=yg, yaw=ag, result=res, roll=bool(roll))

    def distance(self, y, yaw=0.0, roll=0.0, dz=0.0, *, backend="warp") -> DistanceFunction:
        """The distance function over the whole wheel grid at given positions.

        ``y`` [m], ``yaw`` [rad], ``roll`` [rad] and ``dz`` [m] (from the centred
        position, positive down) broadcast to (n,). ``gap`` is the vertical
        gap of each station's closest point (negative = penetration).
        """
        y, yaw, roll, dz = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=np.float64))
                                                 for a in (y, yaw, roll, dz)))
        y, yaw, roll, dz = (a.ravel().copy() for a in (y, yaw, roll, dz))
        _inputs(y, yaw)
        if np.any(np.abs(roll) > _PHI_MAX) or not np.all(np.isfinite(roll)):
            raise GeometryError(f"|roll| must not exceed {_PHI_MAX} rad")
        if backend not in _BACKENDS:
            raise ParameterError(f"backend must be 'warp' or 'numpy', got {backend!r}")
        dz_abs = dz + self._dz_reference(backend, self.device)
        t = self.tables
        n = y.size
        if backend == "numpy":
            gap, yc, sc = ref.gap_grid(self.side_tables, y, yaw, roll, full=True)
        else:
            wp = warp()
            from ..kernels import geometry as K

            dev = get_device(self.device)
            d = self._device_data(dev)
            ns = d["ns"]
            f64 = lambda a: wp.array(np.ascontiguousarray(a), dtype=wp.float64, device=dev)  # noqa: E731
            g_d = wp.empty((ns, 2 * n), dtype=wp.float64, device=dev)
            y_d = wp.empty((ns, 2 * n), dtype=wp.float64, device=dev)
            s_d = wp.empty((ns, 2 * n), dtype=wp.float64, device=dev)
            _launch_rows(K.gap_grid, (ns, 2 * n), [f64(y), f64(yaw), f64(roll), d["S"], float(t.r0), 1, g_d, y_d, s_d],
                         dev, 2 * n)
            gap = g_d.numpy().T.reshape(n, 2, ns)
            yc = y_d.numpy().T.reshape(n, 2, ns)
            sc = s_d.numpy().T.reshape(n, 2, ns)
        sgn = np.array([-1.0, 1.0])[None, :, None]
        far = gap > 0.5 * _BIG
        gap = np.where(far, _BIG, gap - dz_abs[:, None, None])
        if self.side_tables[0] is self.side_tables[1]:
            x = (t.r0 + t.w_z) * sc
            return DistanceFunction(s_wheel=t.w_s.copy(), y_wheel=t.w_y.copy(), gap=gap, y_track=sgn * yc, x=x)
        ns = gap.shape[-1]
        pad = lambda a: np.pad(a, (0, ns - a.size), mode="edge")  # noqa: E731
        s_w = np.stack([pad(q.w_s) for q in self.side_tables])
        y_w = np.stack([pad(q.w_y) for q in self.side_tables])
        x = (t.r0 + np.stack([pad(q.w_z) for q in self.side_tables]))[None] * sc
        return DistanceFunction(s_wheel=s_w, y_wheel=y_w, gap=gap, y_track=sgn * yc, x=x)


# ---------------------------------------------------------------------------
# helpers shared by the backends
# ---------------------------------------------------------------------------


def _side_pair(profile, kind):
    """(left, right) profiles of ``kind`` from one profile (both sides) or a pair."""
    if isinstance(profile, (tuple, list)):
        if len(profile) != 2:
            raise GeometryError(f"{kind} must be one Profile or a (left, right) pair, got {len(profile)} items")
        pair = tuple(profile)
    else:
        pair = (profile, profile)
    for side, p in zip(("left", "right"), pair):
        if getattr(p, "kind", None) != kind:
            raise GeometryError(f"{kind} ({side}) must be a Profile of kind {kind!r}, got {getattr(p, 'kind', p)!r}")
    return pair


def _inputs(y, yaw):
    """Validated (n,) float64 copies of the positions y [m] and yaw [rad]."""
    try:
        y, yaw = np.broadcast_arrays(np.atleast_1d(np.asarray(y, dtype=np.float64)),
                                     np.atleast_1d(np.asarray(yaw, dtype=np.float64)))
    except ValueError as exc:
        raise GeometryError(f"y and yaw must broadcast to one shape: {exc}") from exc
    y, yaw = y.ravel().copy(), yaw.ravel().copy()
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(yaw))):
        raise GeometryError("y and yaw must be finite (no NaN or inf)")
    if np.any(np.abs(yaw) > _YAW_MAX):
        raise GeometryError(f"|yaw| must not exceed {_YAW_MAX} rad; got {np.abs(yaw).max():.4g} rad "
                            "(yaw is in radians)")
    if np.any(np.abs(y) > _Y_MAX):
        raise GeometryError(f"|y| = {np.abs(y).max():.4g} m is beyond any flange contact (y is in metres)")
    return y, yaw


def _check(raw, y, yaw):
    """Raise NoContactError where a wheel of a solved position has no contact on the rail."""
    chk = raw["chk"]
    nc, nbad, gbest = chk[..., 0], chk[..., 1], chk[..., 2]
    if np.any(nc < 1):
        c, w = np.argwhere(nc < 1)[0]
        raise NoContactError(
            f"at lateral shift y = {y[c] * 1e3:.4g} mm, yaw = {yaw[c] * 1e3:.4g} mrad the "
            f"{('left', 'right')[w]} wheel has no contact point inside its profile (the closest point lies at "
            "the end of the wheel profile or no rail lies below it): the profiles do not meet there; "
            "reduce |y| or check the profiles and the track set-up")
    if np.any(nbad > 0):
        c, w = np.argwhere(nbad > 0)[0]
        raise NoContactError(
            f"at lateral shift y = {y[c] * 1e3:.4g} mm, yaw = {yaw[c] * 1e3:.4g} mrad the contact point of the "
            f"{('left', 'right')[w]} wheel leaves the rail profile: the wheel cannot touch the rail there; "
            "reduce |y| or give a wider rail profile")
    if np.any(gbest > 0.5 * _BIG):
        c, w = np.argwhere(gbest > 0.5 * _BIG)[0]
        raise NoContactError(
            f"at lateral shift y = {y[c] * 1e3:.4g} mm, yaw = {yaw[c] * 1e3:.4g} mrad no part of the "
            f"{('left', 'right')[w]} wheel lies above the rail: the profiles never meet; check the track set-up")


def _assemble(raw, y, yaw, roll, dz_ref):
    """ContactGeometry from a backend's raw output (dz measured from ``dz_ref`` [m])."""
    n = y.size
    gw = raw["chk"][..., 2]  # smallest refined gap per wheel (n, 2)
    if roll:
        dz_abs = 0.5 * (gw[:, 0] + gw[:, 1])
    else:
        dz_abs = np.min(gw, axis=1)
    f = raw["fields"]
    return ContactGeometry(
        y=y, yaw=yaw, roll=raw["phi"].copy() if roll else np.zeros(n), dz=dz_abs - dz_ref,
        delta_r=f["radius"][:, 1, 0] - f["radius"][:, 0, 0], valid=raw["valid"],
        clearance=np.maximum(gw - dz_abs[:, None], 0.0), **f)
