"""Set-up and result types of the contact-geometry stage, and the prepared profile tables.

Frames and sign conventions: ``docs/design.md``; the method: ``docs/theory/geometry.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import GeometryError, ParameterError
from ..units import quantity, quantity_of

__all__ = ["TrackSetup", "ContactGeometry", "DistanceFunction", "GeometryTable", "ProfileTables"]

# numerical constants shared by the Warp engine and its numpy reference
_BIG = 1.0e3          # gap of a station with no rail below it [m] (same as the kernels)
_PHI_MAX = 0.05       # roll bracket [rad]
_YAW_MAX = 0.05       # largest |yaw| accepted [rad]
_Y_MAX = 0.05         # largest |y| accepted [m]
_CAND = 8             # grid minima kept per wheel before refinement
_CHUNK = 32           # stations per thread in the reduction kernel
_TOL_GRID = 1e-9      # roll iteration tolerance on the grid gaps [m] (then refined)
_MAX_IT = 80          # roll iterations at most
_RAIL_SLOPE_MAX = 50.0  # steepest rail part kept (88.9 deg)

#: per-contact result fields of :class:`ContactGeometry`, in the order of the assemble kernel's output
_SLOT_FIELDS = ("gap", "y_wheel", "s_wheel", "y_rail", "s_rail", "x_contact", "radius", "angle",
                "curv_wheel_lat", "curv_wheel_roll", "curv_rail_lat", "y_track", "z_track")


# ---------------------------------------------------------------------------
# track set-up
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackSetup:
    """Track and wheelset set-up (SI units).

    Every field states its unit, bounds and meaning in its metadata
    (:func:`railwear.units.quantity_of`).

    Attributes
    ----------
    gauge : float
        Track gauge [m] between the rails' gauge points (default 1.435).
    gauge_depth : float
        Depth [m] of the gauge point below the (inclined) rail's highest
        point (default 0.014).
    rail_inclination : float
        Rail inclination [-] as a ratio tan(angle) (default 1/40), toward the
        track centre; a rotation about the rail profile's top point. (The
        superelevation of a curve, the track's cant, is another thing.)
    flange_back_spacing : float
        Distance [m] between the wheels' flange backs (default 1.360).
    r0 : float
        Nominal (tape circle) rolling radius [m] (default 0.46).
    rail_gauge_point : float or None
        Lateral coordinate [m], in the rail profile's own (uninclined) frame,
        of the rail point placed at gauge/2; None: the gauge point defined
        by ``gauge_depth``.
    """

    gauge: float = quantity(1.435, "m", "track gauge between the rails' gauge points", bounds=(0.3, 3.0))
    gauge_depth: float = quantity(0.014, "m", "depth of the gauge point below the rail's highest point",
                                  bounds=(0.0, 0.05))
    rail_inclination: float = quantity(1.0 / 40.0, "", "rail inclination toward the track centre, "
                                       "as a ratio tan(angle) (1/40 = 0.025)", bounds=(-0.2, 0.2))
    flange_back_spacing: float = quantity(1.360, "m", "distance between the wheels' flange backs "
                                          "(below the gauge)", bounds=(0.2, 3.0))
    r0: float = quantity(0.46, "m", "nominal (tape circle) rolling radius", bounds=(0.1, 2.0))
    rail_gauge_point: float | None = quantity(None, "m", "lateral coordinate of the rail point placed at "
                                              "gauge/2, in the rail profile's frame (None: from gauge_depth)",
                                              bounds=(-0.1, 0.1))

    def __post_init__(self):
        for name in ("gauge", "gauge_depth", "rail_inclination", "flange_back_spacing", "r0"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
                raise ParameterError(f"TrackSetup.{name} must be a finite number, got {v!r}")
        b = {f.name: quantity_of(f).bounds for f in fields(self)}
        if not b["gauge"][0] < self.gauge < b["gauge"][1]:
            raise ParameterError(f"TrackSetup.gauge = {self.gauge} m is not a track gauge (metres, e.g. 1.435)")
        if not b["gauge_depth"][0] < self.gauge_depth < b["gauge_depth"][1]:
            raise ParameterError(f"TrackSetup.gauge_depth = {self.gauge_depth} m must lie in "
                                 f"({b['gauge_depth'][0]:g}, {b['gauge_depth'][1]:g}) m (e.g. 0.014)")
        lo, hi = b["rail_inclination"]
        if not lo < self.rail_inclination < hi:
            raise ParameterError(f"TrackSetup.rail_inclination = {self.rail_inclination} is a ratio tan(angle) "
                                 f"(1/40 = 0.025); |rail_inclination| < {hi:g}")
        if not b["flange_back_spacing"][0] < self.flange_back_spacing < min(self.gauge, b["flange_back_spacing"][1]):
            raise ParameterError(
                f"TrackSetup.flange_back_spacing = {self.flange_back_spacing} m must lie below the gauge "
                f"{self.gauge} m (e.g. 1.360)")
        if not b["r0"][0] < self.r0 < b["r0"][1]:
            raise ParameterError(f"TrackSetup.r0 = {self.r0} m is not a wheel radius (metres, e.g. 0.46)")
        lo, hi = b["rail_gauge_point"]
        if self.rail_gauge_point is not None and not (np.isfinite(self.rail_gauge_point)
                                                      and lo < self.rail_gauge_point < hi):
            raise ParameterError(f"TrackSetup.rail_gauge_point = {self.rail_gauge_point} m must be a lateral "
                                 f"coordinate of the rail profile in metres (|y| < {hi:g})")

    @property
    def rail_inclination_angle(self) -> float:
        """Rail inclination angle [rad] (atan of ``rail_inclination``)."""
        return math.atan(self.rail_inclination)


# ---------------------------------------------------------------------------
# prepared profile tables (read by both backends)
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ProfileTables:
    """The wheel grid and the inclined-rail table of a wheel/rail pair, with the settings
    of the contact search: everything the kernels and their numpy reference read.

    Built once by :class:`~railwear.geometry.WheelRailGeometry` (the arrays are
    read-only). Wheel arrays have shape (ns,), one entry per grid station;
    rail arrays shape (nr,), one entry per node of the uniform lateral table.

    Attributes
    ----------
    r0 : float
        Nominal rolling radius [m] (``TrackSetup.r0``).
    h : float
        Arc-length step [m] of the wheel grid.
    e_tape : float
        Body lateral coordinate [m] of the wheel profile's origin (tape circle).
    w_s, w_y, w_z : ndarray (ns,)
        Arc length, lateral coordinate and radius increase [m] of the wheel stations.
    w_ty, w_tz : ndarray (ns,)
        Unit tangent [-] of the wheel profile at the stations.
    w_curv : ndarray (ns,)
        Curvature [1/m] of the wheel profile at the stations.
    w_eta : ndarray (ns,)
        Body lateral coordinate [m] of the stations (``e_tape + w_y``).
    r_y0, r_hr : float
        First node and spacing [m] of the rail table (track frame, right rail).
    r_Y, r_z, r_m : ndarray (nr,)
        Lateral position [m], height [m] (track z, down) and slope dz/dY [-] of
        the inclined rail at the nodes.
    r_s, r_dsdY : ndarray (nr,)
        Rail-profile arc length [m] at the nodes and its derivative ds/dY [-].
    r_yprof, r_dydY : ndarray (nr,)
        Lateral coordinate [m] in the rail profile's own frame and dy/dY [-].
    r_curv : ndarray (nr,)
        Curvature [1/m] of the rail profile at the nodes.
    y_rail_offset : float
        Lateral shift [m] of the right rail profile's origin from the track centre.
    separation, prominence : float
        Contact search settings [m] (see ``WheelRailGeometry``).
    max_contacts : int
        Contact slots per wheel.
    """

    r0: float
    h: float
    e_tape: float
    w_s: np.ndarray
    w_y: np.ndarray
    w_z: np.ndarray
    w_ty: np.ndarray
    w_tz: np.ndarray
    w_curv: np.ndarray
    w_eta: np.ndarray
    r_y0: float
    r_hr: float
    r_Y: np.ndarray
    r_z: np.ndarray
    r_m: np.ndarray
    r_s: np.ndarray
    r_dsdY: np.ndarray
    r_yprof: np.ndarray
    r_dydY: np.ndarray
    r_curv: np.ndarray
    y_rail_offset: float
    separation: float
    prominence: float
    max_contacts: int

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v.flags.writeable = False

    @property
    def n_stations(self) -> int:
        """Number of wheel grid stations ns."""
        return int(self.w_s.size)

    @property
    def rail(self) -> tuple:
        """(r_y0, r_hr, r_z, r_m): the rail table as the rail evaluation reads it."""
        return (self.r_y0, self.r_hr, self.r_z, self.r_m)

    @property
    def cand_threshold(self) -> float:
        """Grid minima kept as contact candidates lie within this [m] of a wheel's smallest grid gap.

        Grid gaps exceed the sub-grid ones by at most ~ h^2 ``|g''|`` / 8; the final
        selection uses the refined gaps and the exact separation.
        """
        return self.separation * 1.01 + 1e-7


# ---------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Contact geometry of a batch of n wheelset positions.

    Wheelset level, shape (n,): ``y`` [m], ``yaw`` [rad], ``roll`` [rad]
    (positive lowers the right wheel), ``dz`` [m] (vertical shift of the axle
    centre, positive down, 0 in the centred position), ``delta_r`` [m]
    (r_right - r_left of the primary contacts).

    Per wheel (0 left, 1 right) and contact slot, shape (n, 2, K): slot 0 is
    the primary contact (smallest gap), the others are sorted by gap.
    ``valid`` (bool), ``gap`` [m] (vertical gap above the wheel's smallest,
    0 for slot 0, at most ``separation``), ``y_wheel``/``s_wheel`` [m]
    (lateral coordinate / arc length of the contact point on the wheel
    profile, its own frame), ``y_rail``/``s_rail`` [m] (same on the rail
    profile), ``x_contact`` [m] (longitudinal position of the contact point
    ahead of the axle plane, R sin(theta), from yaw), ``radius`` [m] (rolling
    radius), ``angle`` [rad] (contact angle in the track frame including
    the rail inclination and roll, positive when the contact normal rises
    toward the flange), ``curv_wheel_lat``, ``curv_wheel_roll``
    (= cos(angle)/radius), ``curv_rail_lat`` [1/m] (signed, positive convex),
    ``y_track``, ``z_track`` [m] (contact point in the track frame: lateral
    from the track centre, height positive down from the rail top). Invalid
    slots hold 0.

    ``clearance`` (n, 2) [m]: smallest vertical gap of each wheel in the
    solved position (0 when it touches; > 0 only with ``roll=False``).
    """

    y: np.ndarray
    yaw: np.ndarray
    roll: np.ndarray
    dz: np.ndarray
    delta_r: np.ndarray
    valid: np.ndarray
    gap: np.ndarray
    y_wheel: np.ndarray
    s_wheel: np.ndarray
    y_rail: np.ndarray
    s_rail: np.ndarray
    x_contact: np.ndarray
    radius: np.ndarray
    angle: np.ndarray
    curv_wheel_lat: np.ndarray
    curv_wheel_roll: np.ndarray
    curv_rail_lat: np.ndarray
    y_track: np.ndarray
    z_track: np.ndarray
    clearance: np.ndarray

    @property
    def n(self) -> int:
        """Number of wheelset positions n."""
        return int(self.y.size)

    @property
    def n_contacts(self) -> np.ndarray:
        """Number of valid contacts per wheel, shape (n, 2)."""
        return self.valid.sum(axis=-1)

    def take(self, index) -> "ContactGeometry":
        """The cases ``index`` (anything numpy accepts along the first axis)."""
        return ContactGeometry(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


@dataclass(frozen=True, eq=False)
class DistanceFunction:
    """The distance function over the wheel grid for n given positions.

    ``s_wheel``, ``y_wheel`` (ns,) [m]: the grid stations on the wheel profile
    ((2, ns), one row per side, when the two sides have their own profiles: the
    shorter grid is padded with its last station, whose padded gaps are 1e3 m);
    ``gap`` (n, 2, ns) [m]: vertical gap of each station's closest point to
    the rail (positive = apart; 1e3 m where no rail lies below);
    ``y_track`` (n, 2, ns) [m]: lateral track position of that point;
    ``x`` (n, 2, ns) [m]: its longitudinal position ahead of the axle plane.
    """

    s_wheel: np.ndarray
    y_wheel: np.ndarray
    gap: np.ndarray
    y_track: np.ndarray
    x: np.ndarray


@dataclass(frozen=True, eq=False)
class GeometryTable:
    """Contact geometry on a grid of (y, yaw) (C order, y-major).

    ``y`` (ny,) [m], ``yaw`` (nyaw,) [rad] increasing; ``result`` holds
    n = ny * nyaw cases, case ``i * nyaw + j`` at (y[i], yaw[j]); ``roll``
    tells whether the wheelset roll was solved.
    """

    y: np.ndarray
    yaw: np.ndarray
    result: ContactGeometry
    roll: bool = True

    def field(self, name) -> np.ndarray:
        """A result field reshaped to (ny, nyaw, ...)."""
        a = getattr(self.result, name)
        return a.reshape((self.y.size, self.yaw.size) + a.shape[1:])

    def interpolate(self, y, yaw=0.0) -> ContactGeometry:
        """Contact geometry at (y [m], yaw [rad]) by linear interpolation in y and yaw, per slot.

        Cheap and vectorised; a slot is valid where all the bracketing table
        entries with non-zero weight are valid. Raises GeometryError outside
        the table.
        """
        y, yaw = np.broadcast_arrays(np.atleast_1d(np.asarray(y, dtype=np.float64)),
                                     np.atleast_1d(np.asarray(yaw, dtype=np.float64)))
        y = y.ravel()
        yaw = yaw.ravel()
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(yaw))):
            raise GeometryError("interpolate: y and yaw must be finite")
        iy, wy = _bracket(self.y, y, "y")
        ja, wa = _bracket(self.yaw, yaw, "yaw")
        nyaw = self.yaw.size
        corners = []
        for di, fy in ((0, 1.0 - wy), (1, wy)):
            for dj, fa in ((0, 1.0 - wa), (1, wa)):
                ii = np.minimum(iy + di, self.y.size - 1)
                jj = np.minimum(ja + dj, nyaw - 1)
                corners.append((ii * nyaw + jj, fy * fa))
        res = self.result
        out = {}
        for f in fields(res):
            name = f.name
            a = getattr(res, name)
            if name == "valid":
                v = np.ones((y.size,) + a.shape[1:], dtype=bool)
                for idx, w in corners:
                    wb = (w > 0).reshape((-1,) + (1,) * (a.ndim - 1))
                    v &= a[idx] | ~wb
                out[name] = v
                continue
            acc = 0.0
            for idx, w in corners:
                acc = acc + a[idx] * w.reshape((-1,) + (1,) * (a.ndim - 1))
            out[name] = acc
        out["y"] = y
        out["yaw"] = yaw
        for name in _SLOT_FIELDS:
            out[name] = np.where(out["valid"], out[name], 0.0)
        return ContactGeometry(**out)

    def to_csv(self, path) -> None:
        """Write the table (primary contacts, millimetres and milliradians) as CSV."""
        r = self.result
        yy, aa = np.meshgrid(self.y, self.yaw, indexing="ij")
        cols = {
            "y_mm": yy.ravel() * 1e3, "yaw_mrad": aa.ravel() * 1e3, "roll_mrad": r.roll * 1e3,
            "dz_mm": r.dz * 1e3, "delta_r_mm": r.delta_r * 1e3,
        }
        for w, side in ((0, "left"), (1, "right")):
            cols[f"n_contacts_{side}"] = r.n_contacts[:, w]
            cols[f"y_wheel_{side}_mm"] = r.y_wheel[:, w, 0] * 1e3
            cols[f"y_rail_{side}_mm"] = r.y_rail[:, w, 0] * 1e3
            cols[f"x_contact_{side}_mm"] = r.x_contact[:, w, 0] * 1e3
            cols[f"radius_{side}_mm"] = r.radius[:, w, 0] * 1e3
            cols[f"angle_{side}_deg"] = np.degrees(r.angle[:, w, 0])
        header = ",".join(cols)
        data = np.column_stack(list(cols.values()))
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.9g")


def _bracket(grid, x, name):
    """Cell index i and weight w in [0, 1] of each x on the increasing grid (x = grid[i] + w h)."""
    grid = np.asarray(grid, dtype=np.float64)
    if grid.size == 1:
        if np.any(np.abs(x - grid[0]) > 1e-15):
            raise GeometryError(f"interpolate: the table has the single {name} = {grid[0]:.6g}; "
                                f"got {name} in [{x.min():.6g}, {x.max():.6g}]")
        return np.zeros(x.size, dtype=np.int64), np.zeros(x.size)
    lo, hi = grid[0], grid[-1]
    tol = 1e-12 * max(1.0, abs(hi - lo))
    if np.any(x < lo - tol) or np.any(x > hi + tol):
        raise GeometryError(f"interpolate: {name} in [{x.min():.6g}, {x.max():.6g}] leaves the table range "
                            f"[{lo:.6g}, {hi:.6g}]; build the table over a wider range")
    x = np.clip(x, lo, hi)
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2)
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, w
