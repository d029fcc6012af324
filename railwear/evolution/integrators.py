"""Integrators of the wear evolution ``dw/dd = F(d, w)`` over the running distance ``d`` [m].

The independent variable is the running distance [m] unless the integrator is
given another (:class:`Variable`: the rail's wear runs over the traffic in axle
passages, :data:`PASSAGES`); its steps, bounds, messages and errors are in
that variable's unit.

The explicit Runge-Kutta methods are Butcher tableaus (:class:`ButcherTableau`)
run by one class, :class:`ExplicitRungeKutta`; a tableau with embedded
weights ``b_hat`` makes the method adaptive, with the step-size control of a
:class:`StepController`. ``"smoothed"`` (:class:`Smoothed`) is a
semi-implicit Euler step with a regularising diffusion (see
:mod:`railwear.evolution`). :func:`make_integrator` builds one by name or
class (:data:`METHODS`); :func:`railwear.evolution.integrate` (:mod:`railwear.evolution.drive`)
runs one over a distance and returns an :class:`railwear.evolution.EvolutionResult` with its
statistics and a status.

Results are reproducible to the bit: the order of every floating-point sum
is fixed (:mod:`railwear.evolution.tableau`).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from ..errors import ConvergenceError, ParameterError, StepSizeError
from .diagnostics import laplacian
from .operators import Evaluation, checked_rate
from .tableau import ButcherTableau, StepController, stage_energy, stage_increment

__all__ = [
    "ButcherTableau", "StepController", "IntegratorState", "StepOutcome", "Integrator", "ExplicitRungeKutta",
    "Euler", "Heun", "RK12", "RK23", "Smoothed", "METHODS", "make_integrator", "Variable", "DISTANCE", "PASSAGES",
]

#: A step within this fraction of the remaining distance ends the run exactly.
END_SNAP = 1e-12
#: A distance closer to the end than this fraction [-] of max(1 m, |d_end|) is snapped to the end.
END_TOLERANCE = 1e-9
#: Relative slack [-] on ``max_depth_per_step`` when an adaptive step is checked against it.
CAP_SLACK = 1e-9


# --------------------------------------------------------------------------- the independent variable

@dataclass(frozen=True)
class Variable:
    """The independent variable of an integration, as its messages and errors name it.

    Attributes
    ----------
    symbol : str
        Its symbol (``"d"``).
    unit : str
        Its unit after a number (``"m"``, ``"passages"``).
    name : str
        What it is, in words (``"running distance"``).
    per : str
        Its unit after "per" in a rate (``"m"`` in m/m, ``"passage"`` in m/passage).
    """

    symbol: str = "d"
    unit: str = "m"
    name: str = "running distance"
    per: str = "m"

    def at(self, x) -> str:
        """``"d = 1.5e+04 m"``: the value ``x`` in words."""
        return f"{self.symbol} = {float(x):.6g} {self.unit}"


#: The running distance [m] (the wheel's wear evolution; the default).
DISTANCE = Variable()
#: The traffic in axle passages (the rail's wear evolution, :class:`railwear.evolution.RailWearOperator`).
PASSAGES = Variable(symbol="n", unit="passages", name="traffic in axle passages", per="passage")


def _variable(v) -> Variable:
    if v is None:
        return DISTANCE
    if not isinstance(v, Variable):
        raise ParameterError(f"variable must be a railwear.evolution.Variable (e.g. DISTANCE, PASSAGES), got {v!r}")
    return v


# --------------------------------------------------------------------------- state and steps

@dataclass
class IntegratorState:
    """Everything needed to continue an integration bit-identically.

    Attributes
    ----------
    distance : float
        Running distance [m].
    w : ndarray, shape (n,)
        Wear depth [m].
    h : float
        Next step proposal [m].
    n_steps, n_evals, n_rejected : int
        Accepted steps, operator evaluations and rejected trial steps so far.
    err_prev : float
        Error norm [-] of the last accepted adaptive step.
    f0 : Evaluation or None
        The operator's evaluation at ``(distance, w)`` when known (the FSAL
        stage of rk23).
    """

    distance: float
    w: np.ndarray
    h: float
    n_steps: int = 0
    n_evals: int = 0
    n_rejected: int = 0
    err_prev: float = 1.0
    f0: Evaluation | None = None


@dataclass(frozen=True, eq=False)
class StepOutcome:
    """An accepted step.

    Attributes
    ----------
    state : IntegratorState
        The state after the step.
    h : float
        Step [m].
    dw : ndarray, shape (n,)
        Change of the wear depth [m].
    energy : ndarray, shape (n,), or None
        Energy dissipated per unit area over the step [J/m^2] (None when the
        operator does not report power).
    err : float
        Error norm [-] (nan for fixed-step methods).
    rejected : int
        Trial steps rejected before this one (failed trials included).
    failed_trials : int
        Trials up to and including the last one whose operator evaluation
        raised :class:`railwear.ConvergenceError` (0 when none did): the
        evaluations of the later trials are those of the rest of ``rejected``
        and of this step.
    """

    state: IntegratorState
    h: float
    dw: np.ndarray
    energy: np.ndarray | None
    err: float
    rejected: int
    failed_trials: int = 0


class Integrator:
    """Base class of the integrators: ``step(op, state, d_end) -> StepOutcome``.

    Parameters
    ----------
    step : float, optional
        Fixed step [m] (fixed-step methods; required there).
    max_depth_per_step : float, optional
        Cap [m] on ``max |dw|`` per step.
    min_step : float
        A step below it [m] (other than the last one) raises StepSizeError.
    max_step, first_step : float, optional
        Bound on the step and first step [m] of the adaptive methods.
    rtol, atol : float
        Relative [-] and absolute [m] tolerances of the adaptive methods.
    s : array_like, optional
        Arc-length grid [m] (``"smoothed"``).
    smoothing_length : float
        ``ell`` [m] of ``"smoothed"``.
    total_distance : float, optional
        The whole distance ``D`` [m] of the run (``"smoothed"``: ``eps = ell^2 h / D``).
    controller : StepController, optional
        Step-size control constants of the adaptive methods.
    variable : Variable, optional
        The independent variable (default :data:`DISTANCE`, metres of running
        distance): ``step``, ``min_step``, ``max_step``, ``first_step`` and
        ``total_distance`` are in its unit, and so are the messages.
    """

    name = "base"
    adaptive = False
    fsal = False

    def __init__(self, *, step=None, max_depth_per_step=None, min_step=1.0, max_step=None,
                 first_step=None, rtol=1e-2, atol=1e-6, s=None, smoothing_length=0.0,
                 total_distance=None, controller=None, variable=None):
        self.variable = _variable(variable)
        self.fixed_step = None if step is None else float(step)
        self.cap = None if max_depth_per_step is None else float(max_depth_per_step)
        self.min_step = float(min_step)
        self.max_step = None if max_step is None else float(max_step)
        self.first_step = None if first_step is None else float(first_step)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.s = None if s is None else np.asarray(s, dtype=np.float64)
        self.smoothing_length = float(smoothing_length)
        self.total_distance = None if total_distance is None else float(total_distance)
        self.controller = StepController() if controller is None else controller
        if not self.adaptive and (self.fixed_step is None or not self.fixed_step > 0):
            raise ParameterError(f"method {self.name!r} needs a positive fixed step (integrator.step)")
        if self.cap is not None and not self.cap > 0:
            raise ParameterError("max_depth_per_step must be positive")
        if self.adaptive and not (self.rtol >= 0 and self.atol > 0):
            raise ParameterError("adaptive methods need rtol >= 0 and atol > 0")

    def initial_state(self, w0, d0=0.0) -> IntegratorState:
        """The state at distance ``d0`` [m] with wear depth ``w0`` [m] (1-D, finite)."""
        w = np.array(w0, dtype=np.float64)
        if w.ndim != 1 or w.size == 0:
            raise ParameterError(f"w0 must be a non-empty 1-D array of wear depths [m], got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ParameterError(f"w0 holds {int(np.sum(~np.isfinite(w)))} NaN/inf values; the initial wear "
                                 "depth must be finite")
        h = self.fixed_step if not self.adaptive else (self.first_step or self.max_step or 1e5)
        return IntegratorState(distance=float(d0), w=w, h=float(h))

    def _eval(self, op, state, d, w):
        ev = op.evaluate(d, w)
        state.n_evals += 1
        checked_rate(ev.rate, w.size, self.variable.at(d))
        return ev

    def ensure_f0(self, op, state):
        """The evaluation at the current state (computed once and kept in ``state.f0``)."""
        if state.f0 is None:
            state.f0 = self._eval(op, state, state.distance, state.w)
        return state.f0

    def _limit(self, h, state, k1, d_end):
        """``h`` bounded by ``max_step``, the depth cap (predicted from ``k1``) and the end."""
        if self.max_step is not None:
            h = min(h, self.max_step)
        if self.cap is not None:
            peak = float(np.max(np.abs(k1.rate)))
            if peak > 0 and self.cap / peak < h:
                h = self.cap / peak
                if h < self.min_step and h < d_end - state.distance:
                    raise StepSizeError(self._collapse_message(h, state, 0, "cap", peak=peak))
        remaining = d_end - state.distance
        if h >= remaining * (1 - END_SNAP):
            h = remaining
        return h

    def _collapse_message(self, h, state, rejected, cause, *, peak=None, err=None, failure=None):
        """The StepSizeError text, naming the limit that forced the step below ``min_step``."""
        v = self.variable
        head = (f"step size collapsed to {h:.3g} {v.unit} (< min_step {self.min_step:.3g} {v.unit}) at "
                f"{v.at(state.distance)} after {rejected} rejections")
        if cause == "operator":
            return (f"{head}; the binding limit is the wear-speed operator, which failed at the trial states "
                    f"of every step down to this one (the last: {failure}); the profile is close to one on "
                    "which the operator fails: see the failure's advice")
        if cause == "cap":
            rate = "" if peak is None else (f" (peak wear rate {peak:.3g} m/{v.per}: h <= max_depth_per_step / "
                                            f"peak = {self.cap / peak:.3g} {v.unit})")
            return (f"{head}; the binding limit is max_depth_per_step = {self.cap:.3g} m{rate}, not the error "
                    "tolerance: raise integrator.max_depth_per_step or lower integrator.min_step, or check the "
                    "wear-speed operator for a spike of the wear rate (a contact jump of the worn profile)")
        if err is None or not math.isfinite(err):
            return (f"{head}; the error norm is not finite ({err}): the trial state overflowed; check the "
                    "wear-speed operator for a huge wear rate")
        return (f"{head}; the binding limit is the error tolerance (error norm {err:.3g} > 1 at rtol "
                f"{self.rtol:.3g}, atol {self.atol:.3g} m): loosen rtol/atol, raise the wear-power tolerance "
                "(less noise), or use method='smoothed'")

    def step(self, op, state, d_end) -> StepOutcome:  # pragma: no cover - abstract
        """One accepted step from ``state`` towards ``d_end`` [m]."""
        raise NotImplementedError

    def _new_state(self, state, d_end, w_new, h, h_next, err, f0_new, rejected):
        dist = state.distance + h
        if d_end - dist <= END_TOLERANCE * max(1.0, abs(d_end)):
            dist = d_end
        return IntegratorState(
            distance=dist,
            w=w_new, h=float(h_next), n_steps=state.n_steps + 1, n_evals=state.n_evals,
            n_rejected=state.n_rejected + rejected, err_prev=float(err) if math.isfinite(err) else state.err_prev,
            f0=f0_new,
        )


class ExplicitRungeKutta(Integrator):
    """An explicit Runge-Kutta method given by its :class:`ButcherTableau` (``tableau``).

    Without embedded weights the step is fixed (``step``); with them it is
    adaptive: a trial is accepted when its error norm is <= 1 and its depth
    within ``max_depth_per_step``, and the next step comes from the
    :class:`StepController`. An FSAL tableau hands its last stage on as the
    first stage of the next step.
    """

    tableau: ButcherTableau

    def __init__(self, **options):
        if not isinstance(getattr(self, "tableau", None), ButcherTableau):
            raise ParameterError(f"{type(self).__name__} needs a tableau: subclass ExplicitRungeKutta with "
                                 "tableau = ButcherTableau(...)")
        super().__init__(**options)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "tableau" in cls.__dict__:
            cls.adaptive = cls.tableau.embedded
            cls.fsal = cls.tableau.fsal

    def _trial(self, op, state, h, k1):
        """Stages and solution of one trial step: ``(w_new, evaluations, fsal_stage)``."""
        tb = self.tableau
        d, w = state.distance, state.w
        ks = [k1]
        for i in range(1, tb.n_stages - (1 if tb.fsal else 0)):
            wi = w + stage_increment(h, tb.a[i], [k.rate for k in ks])
            ks.append(self._eval(op, state, d + tb.c[i] * h, wi))
        w_new = w + stage_increment(h, tb.b, [k.rate for k in ks])
        last = None
        if tb.fsal:
            last = self._eval(op, state, d + h, w_new)
            ks.append(last)
        return w_new, ks, last

    def step(self, op, state, d_end):
        tb = self.tableau
        k1 = self.ensure_f0(op, state)
        if not self.adaptive:
            h = self._limit(self.fixed_step, state, k1, d_end)
            w_new, ks, last = self._trial(op, state, h, k1)
            en = stage_energy(h, tb.b, ks)
            new = self._new_state(state, d_end, w_new, h, self.fixed_step, float("nan"), last, 0)
            return StepOutcome(new, h, w_new - state.w, en, float("nan"), 0)
        ctl = self.controller
        h = self._limit(state.h, state, k1, d_end)
        rejected = failed = 0
        cause, err, failure = None, float("nan"), None
        while True:
            if h < self.min_step and h < d_end - state.distance:
                if cause is None:  # the proposal of the previous step's error control
                    cause, err = "tolerance", state.err_prev
                raise StepSizeError(self._collapse_message(h, state, rejected, cause, err=err, failure=failure)) \
                    from (failure if cause == "operator" else None)
            try:
                w_new, ks, last = self._trial(op, state, h, k1)
            except ConvergenceError as exc:
                # a recoverable failure of the operator at a trial state (as an ODE solver treats a
                # right-hand side that cannot be evaluated there): a too long step predicted a
                # profile on which, e.g., the mean power does not converge; the step is retried
                # shorter, and the collapse below min_step raises with this failure as its cause
                rejected += 1
                failed = rejected
                cause, failure, h = "operator", exc, h * ctl.cap_factor
                continue
            e = stage_increment(h, tb.error_weights, [k.rate for k in ks])
            err = ctl.norm(e, state.w, w_new, self.rtol, self.atol)
            too_deep = self.cap is not None and float(np.max(np.abs(w_new - state.w))) > self.cap * (1 + CAP_SLACK)
            if err <= 1.0 and not too_deep:
                break
            rejected += 1
            # the reduction comes from the error when it exceeds 1, else from the depth cap
            if err > 1.0:
                cause, h = "tolerance", h * ctl.factor(err, tb.error_order)
            else:
                cause, h = ("cap" if too_deep else "tolerance"), h * ctl.cap_factor
        h_next = h * ctl.factor(err, tb.error_order)
        if self.max_step is not None:
            h_next = min(h_next, self.max_step)
        en = stage_energy(h, tb.b, ks)
        new = self._new_state(state, d_end, w_new, h, h_next, err, last, rejected)
        return StepOutcome(new, h, w_new - state.w, en, err, rejected, failed)


class Euler(ExplicitRungeKutta):
    """Explicit Euler, fixed step: the naive "amplified wear coefficient" baseline."""

    name = "euler"
    tableau = ButcherTableau(c=(0.0,), a=((),), b=(1.0,), order=1)


class Heun(ExplicitRungeKutta):
    """Heun's method (explicit trapezoid, order 2), fixed step."""

    name = "heun"
    tableau = ButcherTableau(c=(0.0, 1.0), a=((), (1.0,)), b=(0.5, 0.5), order=2)


class RK12(ExplicitRungeKutta):
    """Heun-Euler embedded pair (orders 2 and 1): Heun's solution, Euler's as the estimate."""

    name = "rk12"
    tableau = ButcherTableau(c=(0.0, 1.0), a=((), (1.0,)), b=(0.5, 0.5), order=2,
                             b_hat=(1.0, 0.0), error_order=1)


class RK23(ExplicitRungeKutta):
    """Bogacki-Shampine 3(2) pair, FSAL (3 new evaluations per accepted step)."""

    name = "rk23"
    tableau = ButcherTableau(
        c=(0.0, 0.5, 0.75, 1.0),
        a=((), (0.5,), (0.0, 0.75), (2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0)),
        b=(2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0, 0.0), order=3,
        b_hat=(7.0 / 24.0, 1.0 / 4.0, 1.0 / 3.0, 1.0 / 8.0), error_order=2,
    )


class Smoothed(Integrator):
    """Semi-implicit Euler with a regularising diffusion, fixed step.

    ``(I - eps L) w_{n+1} = w_n + h F(d_n, w_n)``, ``L`` the conservative
    Laplacian on ``s`` (:func:`railwear.evolution.laplacian`) and
    ``eps = smoothing_length^2 h / total_distance`` [m^2] (see
    :mod:`railwear.evolution`). Needs ``s``, ``total_distance`` and ``step``.
    """

    name = "smoothed"

    def __init__(self, **kw):
        super().__init__(**kw)
        if self.s is None:
            raise ParameterError("method 'smoothed' needs the arc-length grid s")
        if not self.smoothing_length >= 0:
            raise ParameterError("smoothing_length must be >= 0")
        if self.total_distance is None or not self.total_distance > 0:
            raise ParameterError("method 'smoothed' needs the total distance (eps = ell^2 h / D)")
        self._M, self._K = laplacian(self.s)

    def step(self, op, state, d_end):
        k1 = self.ensure_f0(op, state)
        h = self._limit(self.fixed_step, state, k1, d_end)
        rhs = state.w + h * k1.rate
        eps = self.smoothing_length ** 2 * h / self.total_distance
        if eps > 0:
            A = (self._M - eps * self._K).tocsc()
            w_new = spla.spsolve(A, self._M @ rhs)
        else:
            w_new = rhs
        en = None if k1.energy_rate is None else h * k1.energy_rate
        new = self._new_state(state, d_end, np.asarray(w_new, dtype=np.float64), h, self.fixed_step,
                              float("nan"), None, 0)
        return StepOutcome(new, h, new.w - state.w, en, float("nan"), 0)


#: The integrators by name.
METHODS = {"euler": Euler, "heun": Heun, "rk12": RK12, "rk23": RK23, "smoothed": Smoothed}


def _integrator_class(method):
    if isinstance(method, type) and issubclass(method, Integrator):
        return method
    if isinstance(method, str) and method in METHODS:
        return METHODS[method]
    raise ParameterError(f"unknown integration method {method!r}; choose one of {sorted(METHODS)} or pass an "
                         "Integrator subclass")


def make_integrator(method, **options) -> Integrator:
    """An integrator by name (a key of :data:`METHODS`) or class (an :class:`Integrator` subclass).

    ``options`` are the keyword arguments of :class:`Integrator`; an unknown
    one raises ParameterError.
    """
    cls = _integrator_class(method)
    params = inspect.signature(cls.__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        params = inspect.signature(Integrator.__init__).parameters
    known = [p for p in params if p != "self"]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ParameterError(f"unknown integrator options {unknown}; the options are {known}")
    return cls(**options)
