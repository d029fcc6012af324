"""Parameters of the single wheelset, the checks of its speed and state arguments,
and the creep-force law the parameters select.

Every field of :class:`WheelsetParams` carries its SI unit, its bounds and a
one-line description in its metadata (:func:`railwear.units.quantity`); the
study configuration's ``[vehicle]`` section and the command line read the
defaults from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..contact import default_creep_table, exact_creep_table, shen_hedrick_elkins
from ..errors import ParameterError
from ..units import quantity, quantity_of

__all__ = ["WheelsetParams", "Curve", "check_curve", "GRAVITY", "check_speed", "check_state", "SPEED_RANGE",
           "check_time_span", "MAX_SIM_TIME", "MAX_OUTPUT_POINTS", "STATE_ATOL", "N_BOGIE_STATE", "check_bogie_state",
           "wheelset_positions"]

_FLAGS = ("flange_spring", "gyro")

#: standard acceleration of gravity [m/s^2] (CGPM 1901)
GRAVITY = 9.80665

#: absolute tolerances of a wheelset state (y [m], psi [rad], ydot [m/s], psidot [rad/s]) at rtol 1e-4 (they
#: scale with rtol), for the SciPy path and the batched engines of the wheelset and of the bogie
STATE_ATOL = (1e-7, 1e-7, 1e-5, 1e-5)

#: states of the bogie: per wheelset (y, psi, ydot, psidot), leading (0) then trailing (1), then the frame's
N_BOGIE_STATE = 12


@dataclass(frozen=True)
class WheelsetParams:
    """Parameters of the single wheelset (SI units).

    Defaults: the wheelset of Cooperrider's bogie used by True's group
    (Kaas-Petersen 1986, Knudsen-Feldberg-True 1992, True 1993), as read in the
    DTU code DYTSI (CooperriderModel.cpp and its S1002/UIC60 1:40 input). The
    nominal rolling radius is not a wheelset parameter: the spin radius comes
    from the contact geometry (:class:`railwear.wheelset.WheelsetModel`), the
    nominal radius of the track set-up is ``geometry.setup.r0``.

    Attributes
    ----------
    m : float
        Wheelset mass [kg] (1022).
    I_y : float
        Spin inertia [kg m^2] (80), for the gyroscopic term.
    I_z : float
        Yaw inertia [kg m^2] (678).
    e : float
        Half distance between the nominal contact points [m] (0.75); used only
        when the geometry does not give the tape-circle position.
    k_y : float
        Primary lateral spring per side [N/m] (1.823e6).
    k_x : float
        Primary longitudinal spring per side [N/m] (3.646e6).
    d : float
        Lateral arm of the longitudinal springs [m] (1.0, a typical primary
        spring arm; the sources do not give it); yaw stiffness ``2 k_x d^2``.
    c_y, c_psi : float
        Optional lateral [N s/m] and yaw [N m s/rad] dampers (0).
    Q : float
        Vertical wheel load [N] (6.66e4 = 54314 kg g / 8).
    mu : float
        Friction coefficient [-] (0.15), in (0, 1.5).
    E, nu : float
        Young's modulus [Pa] (2.1e11) and Poisson's ratio [-] (0.28), nu in [0, 0.5).
    flange_spring : bool
        Use True's dead-band flange spring (False).
    flange_delta : float
        Its dead band [m] (9.1e-3).
    flange_k0 : float
        Its stiffness [N/m] (1.46e7).
    gyro : bool
        Include the gyroscopic coupling of the spinning axle (True).
    """

    m: float = quantity(1022.0, "kg", "wheelset mass", positive=True, bounds=(1.0, 1.0e5))
    I_y: float = quantity(80.0, "kg m^2", "spin inertia of the wheelset (gyroscopic term)", positive=True,
                          bounds=(1.0e-3, 1.0e5))
    I_z: float = quantity(678.0, "kg m^2", "yaw inertia of the wheelset", positive=True, bounds=(1.0e-3, 1.0e5))
    e: float = quantity(0.75, "m", "half distance between the nominal contact points (used only when the "
                        "geometry gives no tape-circle position)", positive=True, bounds=(0.1, 2.0))
    k_y: float = quantity(1.823e6, "N/m", "primary lateral spring per side", nonneg=True, bounds=(0.0, 1.0e10))
    k_x: float = quantity(3.646e6, "N/m", "primary longitudinal spring per side", nonneg=True,
                          bounds=(0.0, 1.0e10))
    d: float = quantity(1.0, "m", "lateral arm of the longitudinal springs (yaw stiffness 2 k_x d^2)",
                        nonneg=True, bounds=(0.0, 5.0))
    c_y: float = quantity(0.0, "N s/m", "lateral damper", nonneg=True, bounds=(0.0, 1.0e8))
    c_psi: float = quantity(0.0, "N m s/rad", "yaw damper", nonneg=True, bounds=(0.0, 1.0e8))
    Q: float = quantity(6.66e4, "N", "vertical wheel load", positive=True, bounds=(1.0, 1.0e6))
    mu: float = quantity(0.15, "", "friction coefficient", bounds=(0.0, 1.5))
    E: float = quantity(2.1e11, "Pa", "Young's modulus of wheel and rail", positive=True, bounds=(1.0e9, 2.0e12))
    nu: float = quantity(0.28, "", "Poisson's ratio of wheel and rail, in [0, 0.5)", nonneg=True,
                         bounds=(0.0, 0.5))
    flange_spring: bool = quantity(False, None, "use True's dead-band flange spring")
    flange_delta: float = quantity(9.1e-3, "m", "dead band of the flange spring", positive=True,
                                   bounds=(0.0, 0.05))
    flange_k0: float = quantity(1.46e7, "N/m", "stiffness of the flange spring", nonneg=True, bounds=(0.0, 1.0e10))
    gyro: bool = quantity(True, None, "include the gyroscopic coupling of the spinning axle")

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _FLAGS:
                if not isinstance(v, (bool, np.bool_)):
                    raise ParameterError(f"WheelsetParams.{f.name} must be True or False, got {v!r}")
                continue
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"WheelsetParams.{f.name} must be a number, got {v!r}") from None
            if not math.isfinite(fv):
                raise ParameterError(f"WheelsetParams.{f.name} must be finite, got {v!r}")
        for f in fields(self):
            if quantity_of(f).positive and getattr(self, f.name) <= 0:
                raise ParameterError(
                    f"WheelsetParams.{f.name} must be > 0, got {getattr(self, f.name)!r}; "
                    "masses, inertias, lengths, loads and moduli are positive")
        for f in fields(self):
            if f.name != "nu" and quantity_of(f).nonneg and getattr(self, f.name) < 0:
                raise ParameterError(
                    f"WheelsetParams.{f.name} must be >= 0, got {getattr(self, f.name)!r}")
        if not (0.0 < self.mu < 1.5):
            raise ParameterError(f"WheelsetParams.mu must lie in (0, 1.5), got {self.mu!r}")
        if not (0.0 <= self.nu < 0.5):
            raise ParameterError(f"WheelsetParams.nu must lie in [0, 0.5), got {self.nu!r}")
        for f in fields(self):
            q = quantity_of(f)
            if q.bounds is not None and not q.contains(getattr(self, f.name)):
                u = f" {q.unit}" if q.unit else ""
                raise ParameterError(f"WheelsetParams.{f.name} = {getattr(self, f.name)!r}{u} must lie in "
                                     f"{q.interval()}{u} ({q.doc}; the range of real wheelsets, "
                                     "scale models included)")

    @property
    def G(self) -> float:
        """Shear modulus [Pa], G = E / (2 (1 + nu)) (8.203e10 Pa for the defaults)."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def k_lat(self) -> float:
        """Total lateral suspension stiffness 2 k_y [N/m]."""
        return 2.0 * self.k_y

    @property
    def k_yaw(self) -> float:
        """Yaw suspension stiffness 2 k_x d^2 [N m/rad]."""
        return 2.0 * self.k_x * self.d ** 2


@dataclass(frozen=True)
class Curve:
    """A steady curve of the track: radius, direction and superelevation (cant).

    The track frame follows the curve (docs/theory/curving.md): x along the
    track centre line, y to the right in the plane of the rails, z normal to
    it, down. Its yaw rate is ``V * curvature``; the wheelset's yaw is measured
    from the radial direction.

    Attributes
    ----------
    radius : float
        Radius of the track centre line [m]; ``inf`` (the default) is tangent
        track. At least 10 m.
    direction : str
        ``"right"`` (the centre of the curve lies at +y, the left rail is the
        outer one) or ``"left"``.
    superelevation : float
        Cant: height of the outer rail over the inner one [m], measured over
        ``cant_base`` (0 to 0.3 m; 0 on tangent track).
    cant_base : float
        Lateral distance between the rails' nominal contact points over which
        the superelevation is measured [m] (1.5 m for standard gauge, EN 13803).

    The cant angle is ``theta = asin(superelevation / cant_base)``;
    :meth:`from_angle` builds a curve from it.
    """

    radius: float = quantity(math.inf, "m", "radius of the curve's centre line (inf: tangent track)",
                             positive=True, bounds=(10.0, None))
    direction: str = quantity("right", None, "direction the track turns, 'left' or 'right'",
                              choices=("left", "right"))
    superelevation: float = quantity(0.0, "m", "cant: height of the outer rail over the inner one",
                                     config_unit="mm", nonneg=True, bounds=(0.0, 0.3))
    cant_base: float = quantity(1.5, "m", "lateral distance over which the superelevation is measured",
                                positive=True, bounds=(0.5, 2.5))

    def __post_init__(self):
        if self.direction not in ("left", "right"):
            raise ParameterError(f"Curve.direction must be 'left' or 'right', got {self.direction!r}")
        for f in fields(self):
            if f.name == "direction":
                continue
            v = getattr(self, f.name)
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"Curve.{f.name} must be a number, got {v!r}") from None
            q = quantity_of(f)
            if math.isnan(fv) or (f.name != "radius" and not math.isfinite(fv)) or not q.contains(fv):
                iv = "(10, inf]" if f.name == "radius" else q.interval()
                raise ParameterError(f"Curve.{f.name} = {v!r} {q.unit} must lie in {iv} {q.unit} ({q.doc})")
        if math.isinf(self.radius) and self.superelevation > 0:
            raise ParameterError("a tangent track (Curve.radius = inf) has no superelevation; give the curve's "
                                 "radius or superelevation = 0")
        if self.superelevation >= self.cant_base:
            raise ParameterError(f"Curve.superelevation ({self.superelevation!r} m) must be smaller than "
                                 f"cant_base ({self.cant_base!r} m)")

    @classmethod
    def from_angle(cls, radius, direction="right", angle=0.0, cant_base=1.5) -> "Curve":
        """The curve of cant angle ``angle`` [rad] (superelevation ``cant_base * sin(angle)``)."""
        try:
            angle = float(angle)
        except (TypeError, ValueError):
            raise ParameterError(f"the cant angle must be a number [rad], got {angle!r}") from None
        if not (0.0 <= angle < 0.2):
            raise ParameterError(f"the cant angle must lie in [0, 0.2) rad, got {angle!r}")
        return cls(radius=radius, direction=direction, superelevation=float(cant_base) * math.sin(angle),
                   cant_base=cant_base)

    @property
    def side(self) -> float:
        """+1 for a right curve, -1 for a left one (the side of the curve's centre, in y)."""
        return 1.0 if self.direction == "right" else -1.0

    @property
    def curvature(self) -> float:
        """Signed curvature of the centre line [1/m]: ``side / radius`` (0 on tangent track)."""
        return 0.0 if math.isinf(self.radius) else self.side / float(self.radius)

    @property
    def cant_angle(self) -> float:
        """Cant angle [rad], ``asin(superelevation / cant_base)`` (>= 0: the outer rail is higher)."""
        return math.asin(self.superelevation / self.cant_base)

    @property
    def is_tangent(self) -> bool:
        """True for tangent track without cant: the curve terms vanish (and are skipped)."""
        return math.isinf(self.radius) and self.superelevation == 0.0

    def lateral_acceleration(self, V) -> float:
        """Unbalanced lateral acceleration in the plane of the rails [m/s^2], positive outward
        (cant deficiency), negative for cant excess: ``V^2 / R cos(theta) - g sin(theta)``."""
        th = self.cant_angle
        return float(V) ** 2 * abs(self.curvature) * math.cos(th) - GRAVITY * math.sin(th)

    def lateral_acceleration_y(self, V) -> float:
        """The unbalanced lateral acceleration along the track's +y [m/s^2] (the acceleration
        the rail forces must give the masses): ``V^2 curvature cos(theta) - side g sin(theta)``."""
        th = self.cant_angle
        return float(V) ** 2 * self.curvature * math.cos(th) - self.side * GRAVITY * math.sin(th)

    @property
    def balanced_speed(self) -> float:
        """Speed [m/s] of zero unbalanced lateral acceleration, ``sqrt(g R tan(theta))``
        (0 without cant; inf on tangent track)."""
        if math.isinf(self.radius):
            return math.inf
        return math.sqrt(GRAVITY * self.radius * math.tan(self.cant_angle))

    def cant_deficiency(self, V) -> float:
        """Cant deficiency [m] at speed V [m/s] (EN 13803): ``cant_base V^2 / (g R) - superelevation``
        (negative: cant excess); the small-angle form of :meth:`lateral_acceleration`."""
        return self.cant_base * float(V) ** 2 * abs(self.curvature) / GRAVITY - self.superelevation


def check_curve(curve):
    """``curve`` checked: a :class:`Curve`, or None for tangent track; a tangent Curve without
    cant is returned as None (the curve terms are then skipped, so the tangent results are
    bit-identical). Raises :class:`ParameterError` for anything else."""
    if curve is None:
        return None
    if not isinstance(curve, Curve):
        raise ParameterError(f"curve must be a railwear.wheelset.Curve or None (tangent track), "
                             f"got {type(curve).__name__}")
    return None if curve.is_tangent else curve


#: speeds the wheelset model accepts [m/s], closed interval: below 1e-2 m/s the creepages
#: (slip / V) make the equations of motion so stiff that the integration hangs (measured:
#: 0.17 s for 0.5 s of running at 1e-3 m/s, more than 20 s at 1e-6 m/s); 1000 m/s is six
#: times the wheel-rail speed record (160 m/s) and leaves room for bifurcation sweeps
SPEED_RANGE = (1.0e-2, 1.0e3)


def check_speed(V) -> float:
    """``V`` as a float [m/s]; raises :class:`ParameterError` unless it is finite, > 0 and
    within :data:`SPEED_RANGE`."""
    try:
        V = float(V)
    except (TypeError, ValueError):
        raise ParameterError(f"speed V must be a number [m/s], got {V!r}") from None
    if not (math.isfinite(V) and V > 0):
        raise ParameterError(f"speed V must be > 0 m/s, got {V!r}")
    lo, hi = SPEED_RANGE
    if not lo <= V <= hi:
        raise ParameterError(f"speed V = {V!r} m/s must lie in [{lo:g}, {hi:g}] m/s (a slower wheelset makes the "
                             "equations of motion too stiff to integrate; a faster one is beyond any railway)")
    return V


#: longest simulated time of one :meth:`WheelsetModel.simulate` call [s] (about 200 s of
#: computing at 140 m/s; a hunting period is about 0.1 s) and most output points of one call
MAX_SIM_TIME = 1000.0
MAX_OUTPUT_POINTS = 2_000_000


def check_time_span(t_span, t_eval=None, dt_out=None):
    """The checked time arguments of a simulation: ``(t0, t1, t_eval)``.

    ``t_span`` (t0, t1) [s] must be finite, increasing and at most :data:`MAX_SIM_TIME`
    long; ``dt_out`` [s] finite and > 0 (it becomes ``t_eval``); ``t_eval`` [s] finite,
    sorted, inside ``t_span``; at most :data:`MAX_OUTPUT_POINTS` output points.
    Raises :class:`ParameterError` naming the argument.
    """
    try:
        t0, t1 = (float(t_span[0]), float(t_span[1]))
        if len(t_span) != 2:
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise ParameterError(f"t_span must be (t0, t1) in seconds, got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise ParameterError(f"t_span must be finite, got {t_span!r}; simulate a finite time and continue "
                             "from final_state")
    if not t1 > t0:
        raise ParameterError(f"t_span must be increasing, got {t_span!r}")
    if t1 - t0 > MAX_SIM_TIME:
        raise ParameterError(f"t_span covers {t1 - t0:g} s, more than {MAX_SIM_TIME:g} s of simulated time in one "
                             "call; split the run into several calls (each starting from the last final_state)")
    if dt_out is not None and t_eval is None:
        try:
            dt = float(dt_out)
        except (TypeError, ValueError):
            raise ParameterError(f"dt_out must be a time step in seconds, got {dt_out!r}") from None
        if not (math.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt_out must be finite and > 0 s, got {dt_out!r}")
        if (t1 - t0) / dt > MAX_OUTPUT_POINTS:
            raise ParameterError(f"dt_out = {dt:g} s gives more than {MAX_OUTPUT_POINTS} output points over "
                                 f"{t1 - t0:g} s; raise dt_out")
        t_eval = np.linspace(t0, t1, int(round((t1 - t0) / dt)) + 1)
    elif t_eval is not None:
        try:
            te = np.asarray(t_eval, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            raise ParameterError(f"t_eval must be an array of times [s], got {t_eval!r}") from None
        if te.size > MAX_OUTPUT_POINTS:
            raise ParameterError(f"t_eval must be at most {MAX_OUTPUT_POINTS} times [s]")
        if not np.all(np.isfinite(te)):
            raise ParameterError("t_eval must be finite")
        if te.size and (np.any(np.diff(te) < 0) or te[0] < t0 or te[-1] > t1):
            raise ParameterError(f"t_eval must be sorted and lie inside t_span = ({t0:g}, {t1:g}) s")
        t_eval = te
    return t0, t1, t_eval


def check_state(state, name="initial_state") -> np.ndarray:
    """A wheelset state (y [m], psi [rad], ydot [m/s], psidot [rad/s]) as a float64 array (4,).

    Raises :class:`ParameterError` for another shape or a non-finite entry.
    """
    s = np.asarray(state, dtype=np.float64).ravel()
    if s.shape != (4,):
        raise ParameterError(f"{name} must be (y, psi, ydot, psidot), got shape {np.shape(state)}")
    if not np.all(np.isfinite(s)):
        raise ParameterError(f"{name} must be finite, got {state!r}")
    return s


def check_bogie_state(state, name="initial_state") -> np.ndarray:
    """A bogie state (12,) as float64: per wheelset (y [m], psi [rad], ydot [m/s], psidot [rad/s]),
    leading then trailing, then the frame's. Raises :class:`ParameterError` naming ``name``."""
    try:
        s = np.asarray(state, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be {N_BOGIE_STATE} numbers, got {state!r}") from None
    if s.shape != (N_BOGIE_STATE,):
        raise ParameterError(f"{name} must hold {N_BOGIE_STATE} numbers (y, psi, ydot, psidot of the leading "
                             f"wheelset, the trailing wheelset and the frame), got shape {np.shape(state)}")
    if not np.all(np.isfinite(s)):
        raise ParameterError(f"{name} must be finite, got {state!r}")
    return s


def wheelset_positions(x, b) -> np.ndarray:
    """Track positions [m] of a bogie's wheelsets, (..., 2) (leading, trailing), from the bogie's
    position ``x`` [m] (that of its trailing wheelset, so that a run from x = 0 stays on a track
    that starts there) and its half wheelbase ``b`` [m]: the leading wheelset runs 2 b ahead."""
    x = np.asarray(x, dtype=np.float64)
    return np.stack([x + 2.0 * float(b), x], axis=-1)


def _make_law(contact_law, params: WheelsetParams, device):
    """Return (name, law(a, b, N, creepage) -> (Fx, Fy, Mz)) of a creep-law choice.

    ``device``: where the creep table of "fastsim" / "exact" is built."""
    mu, G, nu = params.mu, params.G, params.nu
    if callable(contact_law):
        return getattr(contact_law, "__name__", "custom"), contact_law
    if contact_law == "she":
        def law(a, b, N, c):
            return shen_hedrick_elkins(a, b, N, c, mu=mu, G=G, nu=nu)
        return "she", law
    if contact_law in ("fastsim", "exact"):
        if contact_law == "exact":
            table = exact_creep_table(nu=nu, device=device)
        else:
            table = default_creep_table(device=device)

        def law(a, b, N, c):
            return table.forces(a, b, N, c, mu=mu, G=G, nu=nu)
        law.table = table
        return contact_law, law
    raise ParameterError(
        f"contact_law must be 'she', 'fastsim', 'exact' or a callable, got {contact_law!r}")
