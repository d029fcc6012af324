"""Wear evolution: integrators against exact solutions and against their explicit
formulas bit for bit, observed convergence rates, mass balance, step control and
the result status, the smoothing operator, the wear operator's options, and the
wear laws against their published definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from railwear.errors import ConvergenceError, ParameterError, StepSizeError
from railwear.evolution import (
    GEOMETRY_OPTIONS,
    METHODS,
    MODEL_OPTIONS,
    POWER_OPTIONS,
    RK12,
    ButcherTableau,
    ExplicitRungeKutta,
    IntegratorState,
    StepController,
    SyntheticOperator,
    WearOperator,
    cell_weights,
    high_wavenumber_energy,
    integrate,
    laplacian,
    make_integrator,
    total_variation,
    worn_volume,
)
from railwear.wear import ArchardKTH, EnergyLaw, USFDTGamma

S = np.linspace(0.0, 0.1, 201)
D = 1.0e7  # 10,000 km


def _opts(method, **extra):
    base = {
        "euler": dict(step=D / 8),
        "heun": dict(step=D / 8),
        "rk12": dict(rtol=1e-3, atol=1e-9, first_step=D / 10, max_step=D / 3),
        "rk23": dict(rtol=1e-3, atol=1e-9, first_step=D / 10, max_step=D / 3),
        "smoothed": dict(step=D / 8, s=S, smoothing_length=2e-3),
    }[method]
    base.update(extra)
    return base


# ---------------------------------------------------------------- exact solutions

@pytest.mark.parametrize("method", sorted(METHODS))
def test_constant_wear_speed_is_reproduced(method):
    """dw/dd = c (constant in distance): w(D) = c D exactly (up to rounding).

    For the smoothed method, c is uniform along s (the diffusion of a uniform
    field vanishes); a non-uniform c is the next test."""
    c = 1e-11 * (1.0 + 0.5 * np.sin(40 * S)) if method != "smoothed" else np.full(S.size, 1.3e-11)
    r = integrate(lambda d, w: c, np.zeros(S.size), D, method, **_opts(method))
    assert r.distance[-1] == D
    np.testing.assert_allclose(r.w[-1], c * D, rtol=1e-12, atol=0)
    if not METHODS[method].adaptive:
        assert len(r.steps) == 8
    else:  # a constant rate has a zero error estimate (up to rounding)
        assert np.all(r.errors < 1e-10)


def test_smoothed_without_smoothing_is_euler_and_conserves_volume():
    c = 1e-11 * (1.0 + 0.5 * np.sin(40 * S))
    r0 = integrate(lambda d, w: c, np.zeros(S.size), D, "smoothed", step=D / 8, s=S, smoothing_length=0.0)
    np.testing.assert_allclose(r0.w[-1], c * D, rtol=1e-12)
    r1 = integrate(lambda d, w: c, np.zeros(S.size), D, "smoothed", step=D / 8, s=S, smoothing_length=3e-3)
    # the smoothing moves material along s but never creates or removes any
    v_exact = worn_volume(S, c * D, 1.0)
    assert abs(worn_volume(S, r1.w[-1], 1.0) - v_exact) <= 1e-12 * v_exact
    assert total_variation(r1.w[-1]) < total_variation(c * D)


@pytest.mark.parametrize("method", ["rk12", "rk23"])
def test_adaptive_meets_tolerance_and_converges(method):
    """Linear relaxation dw/dd = lam (w_inf - w) with exact w = w_inf (1 - exp(-lam d)).

    The controller bounds the local error per step by atol + rtol |w|; the global
    error of a contractive problem stays within a small multiple of that (we
    allow 3x), and it decreases as the tolerance tightens (ratio >= 4 per 10x
    in rtol for orders 1-2 of the error estimate)."""
    lam = 3.0 / D
    w_inf = 1e-3 * np.exp(-((S - 0.05) / 0.01) ** 2)
    F = lambda d, w: lam * (w_inf - w)  # noqa: E731
    exact = w_inf * (1.0 - math.exp(-lam * D))
    errs = []
    for rtol in (1e-2, 1e-3, 1e-4):
        atol = 1e-9
        r = integrate(F, np.zeros(S.size), D, method, rtol=rtol, atol=atol, first_step=D / 1000, max_step=D)
        e = np.abs(r.w[-1] - exact)
        scaled = float(np.max(e / (atol + rtol * np.abs(exact))))
        assert scaled <= 3.0, (rtol, scaled)
        errs.append(float(np.max(e)))
    assert errs[0] / errs[1] >= 4 and errs[1] / errs[2] >= 4, errs


def test_fixed_step_orders():
    """Global error of Euler ~ h, of Heun ~ h^2 on the linear relaxation problem."""
    lam = 3.0 / D
    w_inf = np.full(S.size, 1e-3)
    F = lambda d, w: lam * (w_inf - w)  # noqa: E731
    exact = w_inf * (1.0 - math.exp(-lam * D))
    for method, order in (("euler", 1), ("heun", 2)):
        e = [np.max(np.abs(integrate(F, np.zeros(S.size), D, method, step=D / n).w[-1] - exact))
             for n in (20, 40)]
        assert abs(math.log2(e[0] / e[1]) - order) < 0.15, (method, e)


# ---------------------------------------------------------------- observed convergence rates

class RK4(ExplicitRungeKutta):
    """The classical fourth-order method, given only by its tableau (method= by class)."""

    name = "rk4"
    tableau = ButcherTableau(c=(0.0, 0.5, 0.5, 1.0), a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                             b=(1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0), order=4)


class ConvergenceRate:
    """Observed order of a method on a problem with a known exact solution.

    Linear relaxation with diffusion on a uniform grid,
    ``dw/dd = lam (w_inf - w) + nu L w``, ``w_inf = a + b cos(k pi s / len)``:
    the cosine is an exact eigenvector of the discrete Laplacian ``L`` (zero-flux
    ends) with eigenvalue ``mu = (2 cos(k pi / (n - 1)) - 2) / ds^2``, so from
    ``w = 0``: ``w(d) = a (1 - exp(-lam d)) + b lam / (lam - nu mu) (1 - exp(-(lam - nu mu) d)) cos``.
    ``nu = ell^2 / D`` is the diffusion of the smoothed method (``nu = 0`` for the
    others, which integrate ``F`` alone). Subclasses set ``method``, ``order`` and
    ``ell``; the test halves the step twice and asks for the order within 0.15.
    """

    method = None
    order = None
    ell = 0.0
    n_steps = (32, 64, 128)
    lam = 3.0 / D
    s = np.linspace(0.0, 0.1, 121)

    def exact(self, d):
        s, n = self.s, self.s.size
        ds = s[1] - s[0]
        mu = (2.0 * math.cos(3 * math.pi / (n - 1)) - 2.0) / ds ** 2
        rate = self.lam - self.ell ** 2 / D * mu
        mode = np.cos(3 * math.pi * s / s[-1])
        return 1e-3 * (1.0 - math.exp(-self.lam * d)) + 4e-4 * self.lam / rate * (1.0 - math.exp(-rate * d)) * mode

    def F(self, d, w):
        w_inf = 1e-3 + 4e-4 * np.cos(3 * math.pi * self.s / self.s[-1])
        return self.lam * (w_inf - w)

    def options(self, h):
        if METHODS.get(self.method) is not None and METHODS[self.method].adaptive:
            # every trial accepted: the step stays h (the error estimate does not matter here)
            return dict(first_step=h, max_step=h, rtol=0.0, atol=1.0)
        if self.method == "smoothed":
            return dict(step=h, s=self.s, smoothing_length=self.ell)
        return dict(step=h)

    def test_observed_order(self):
        errs = []
        for n in self.n_steps:
            r = integrate(self.F, np.zeros(self.s.size), D, self.method, **self.options(D / n))
            assert r.distance[-1] == D and r.steps.size == n and r.n_rejected == 0
            errs.append(float(np.max(np.abs(r.w[-1] - self.exact(D)))))
        observed = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
        assert all(abs(p - self.order) < 0.15 for p in observed), (self.method, observed, errs)


class TestEulerRate(ConvergenceRate):
    method, order = "euler", 1


class TestHeunRate(ConvergenceRate):
    method, order = "heun", 2


class TestRK12Rate(ConvergenceRate):
    method, order = "rk12", 2


class TestRK23Rate(ConvergenceRate):
    method, order = "rk23", 3


class TestSmoothedRate(ConvergenceRate):
    """The smoothed method converges (order 1) to the relaxation with diffusion ell^2 / D."""

    method, order, ell = "smoothed", 1, 5e-3


class TestRK4Rate(ConvergenceRate):
    method, order = RK4, 4


# ---------------------------------------------------------------- bit for bit: the explicit formulas

class _Recording:
    """The synthetic operator, recording the (d, w) of every evaluation."""

    def __init__(self):
        self.op = SyntheticOperator(n=121)
        self.s = self.op.s
        self.args = []

    def evaluate(self, d, w):
        self.args.append((float(d), np.array(w)))
        return self.op.evaluate(d, w)


def _worn_state(op):
    """A worn state (0.2 mm deep), away from w = 0."""
    r = integrate(op, np.zeros(op.s.size), 1e7, "rk12", rtol=0.03, atol=1.2e-5, first_step=1e6, max_step=5e6)
    return IntegratorState(distance=r.distance[-1], w=r.w[-1].copy(), h=3e6)


def _explicit_step(method, op, d, w, h):
    """One step written out as explicit formulas (the evaluation order of the methods'
    definitions): (w_new, error vector or None, energy, FSAL stage or None)."""
    k1 = op.evaluate(d, w)
    if method == "euler":
        return w + h * k1.rate, None, h * k1.energy_rate, None
    if method in ("heun", "rk12"):
        k2 = op.evaluate(d + h, w + h * k1.rate)
        w_new = w + 0.5 * h * (k1.rate + k2.rate)
        en = np.zeros_like(k1.energy_rate) + 0.5 * h * k1.energy_rate + 0.5 * h * k2.energy_rate
        return w_new, (0.5 * h * (k2.rate - k1.rate) if method == "rk12" else None), en, None
    b = (2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0)
    e = (2.0 / 9.0 - 7.0 / 24.0, 1.0 / 3.0 - 1.0 / 4.0, 4.0 / 9.0 - 1.0 / 3.0, -1.0 / 8.0)
    k2 = op.evaluate(d + 0.5 * h, w + 0.5 * h * k1.rate)
    k3 = op.evaluate(d + 0.75 * h, w + 0.75 * h * k2.rate)
    w_new = w + h * (b[0] * k1.rate + b[1] * k2.rate + b[2] * k3.rate)
    k4 = op.evaluate(d + h, w_new)
    err = h * (e[0] * k1.rate + e[1] * k2.rate + e[2] * k3.rate + e[3] * k4.rate)
    en = np.zeros_like(k1.energy_rate)
    for c, k in zip(b, (k1, k2, k3)):
        en = en + (h * c) * k.energy_rate
    return w_new, err, en, k4


@pytest.mark.parametrize("method", ["euler", "heun", "rk12", "rk23"])
def test_tableau_step_is_bit_identical_to_the_explicit_formulas(method):
    """The tableau class evaluates stages, solution, error estimate, energy and the next
    step in the order of the methods' explicit formulas, to the last bit: the operator
    sees the same stage arguments and the step gives the same numbers."""
    opts = dict(step=3e6) if not METHODS[method].adaptive else dict(rtol=0.5, atol=1e-3, first_step=3e6)
    integ = make_integrator(method, **opts)
    st = _worn_state(SyntheticOperator(n=121))
    op_t, op_x = _Recording(), _Recording()
    out = integ.step(op_t, st, 1e8)
    assert out.rejected == 0 and out.h == 3e6
    w_new, e, en, k4 = _explicit_step(method, op_x, st.distance, st.w, out.h)
    assert len(op_t.args) == len(op_x.args)
    for (d_t, w_t), (d_x, w_x) in zip(op_t.args, op_x.args):
        assert d_t == d_x and w_t.tobytes() == w_x.tobytes()
    assert out.state.w.tobytes() == w_new.tobytes()
    assert out.energy.tobytes() == en.tobytes()
    assert out.state.distance == st.distance + out.h
    if e is None:
        assert math.isnan(out.err) and out.state.h == 3e6
    else:
        sc = 1e-3 + 0.5 * np.maximum(np.abs(st.w), np.abs(w_new))
        err = float(np.max(np.abs(e) / sc))
        q = {"rk12": 2, "rk23": 3}[method]
        assert out.err == err
        assert out.state.h == out.h * min(5.0, max(0.2, 0.9 * err ** (-1.0 / q)))
    if method == "rk23":  # FSAL: the last stage is handed on
        assert out.state.f0.rate.tobytes() == k4.rate.tobytes()
    else:
        assert out.state.f0 is None


def test_rk23_tableau_is_fsal_and_the_others_are_not():
    assert METHODS["rk23"].fsal and METHODS["rk23"].tableau.fsal
    assert not any(METHODS[m].fsal for m in ("euler", "heun", "rk12"))
    assert METHODS["rk12"].tableau.error_weights == (-0.5, 0.5)
    with pytest.raises(ParameterError):
        ButcherTableau(c=(0.0, 1.0), a=((), (1.0, 0.0)), b=(0.5, 0.5), order=2)


# ---------------------------------------------------------------- mass balance

@pytest.mark.parametrize("method", sorted(METHODS))
def test_mass_balance_energy_law(method):
    """Volume removed = beta x dissipated energy / density (energy law), to 1e-9.

    Volume: C sum(m_i w_i) (trapezoid weights, reference grid, C = 2 pi r0);
    energy: C sum(m_i E_i), E_i = sum over steps and stages of b_j h P_ij / V, accumulated
    from the power the operator reports (not from the wear rate)."""
    law = EnergyLaw(beta=7.1e-9, density=7850.0)
    op = SyntheticOperator(law=law, V=30.0, n=121)
    D_ = 2e7
    opts = {"euler": dict(step=D_ / 10), "heun": dict(step=D_ / 10),
            "rk12": dict(rtol=0.05, atol=2e-5, first_step=1e6, max_step=5e6),
            "rk23": dict(rtol=0.05, atol=2e-5, first_step=1e6, max_step=5e6),
            "smoothed": dict(step=D_ / 10, s=op.s, smoothing_length=3e-3)}[method]
    r = integrate(op, np.zeros(op.s.size), D_, method, **opts)
    vol = worn_volume(op.s, r.w[-1], op.circumference)
    energy = op.circumference * float(np.dot(cell_weights(op.s), r.energy))
    assert vol > 0
    assert abs(vol - law.beta * energy / law.density) <= 1e-9 * vol


# ---------------------------------------------------------------- step control

@pytest.mark.parametrize("method", sorted(METHODS))
def test_depth_cap_per_step(method):
    op = SyntheticOperator(n=121)
    cap = 2e-5
    opts = {"euler": dict(step=5e6), "heun": dict(step=5e6), "rk12": dict(rtol=0.5, atol=1e-3, first_step=5e6),
            "rk23": dict(rtol=0.5, atol=1e-3, first_step=5e6),
            "smoothed": dict(step=5e6, s=op.s, smoothing_length=1e-3)}[method]
    r = integrate(op, np.zeros(op.s.size), 1e7, method, max_depth_per_step=cap, **opts)
    dw = np.max(np.abs(np.diff(r.w, axis=0)), axis=1)
    # explicit methods: the cap is enforced on the first-stage prediction, the later
    # stages can differ by the change of the power within the step (allow 50 %)
    lim = cap * (1 + 1e-9) if METHODS[method].adaptive or method in ("euler", "smoothed") else 1.5 * cap
    assert np.all(dw <= lim), (dw.max(), cap)
    assert len(r.steps) > 1e7 / 5e6


def test_step_size_collapse_raises():
    """An operator whose rate changes with every evaluation (no smooth solution: the
    error estimate never falls below the tolerance) makes the control reject until
    the step collapses: StepSizeError after a few evaluations, not a hang."""
    n = {"k": 0}

    def F(d, w):
        n["k"] += 1
        return np.full(S.size, 1e-11 * n["k"])

    with pytest.raises(StepSizeError, match="step size collapsed"):
        integrate(F, np.zeros(S.size), D, "rk12", rtol=1e-6, atol=1e-12, first_step=D / 10, min_step=1e3)
    assert n["k"] < 20


def test_nan_rate_is_an_error():
    with pytest.raises(ConvergenceError, match="NaN"):
        integrate(lambda d, w: np.full(S.size, np.nan), np.zeros(S.size), D, "euler", step=D)
    with pytest.raises(ParameterError):
        integrate(lambda d, w: 0 * w, np.zeros(S.size), -1.0, "euler", step=D)
    with pytest.raises(ParameterError, match="unknown integration method"):
        integrate(lambda d, w: 0 * w, np.zeros(S.size), D, "rk99")


def test_method_by_class_is_the_method_by_name():
    op_a, op_b = SyntheticOperator(n=121), SyntheticOperator(n=121)
    kw = dict(rtol=0.03, atol=1.2e-5, first_step=1e6, max_step=5e6)
    a = integrate(op_a, np.zeros(121), 1e7, "rk12", **kw)
    b = integrate(op_b, np.zeros(121), 1e7, RK12, **kw)
    assert a.w.tobytes() == b.w.tobytes() and a.stats == b.stats
    with pytest.raises(ParameterError, match="unknown integration method"):
        make_integrator(dict)


def test_stats_count_steps_and_evaluations():
    op = SyntheticOperator(n=121)
    r = integrate(op, np.zeros(op.s.size), 3e7, "rk12", rtol=0.03, atol=1.2e-5, first_step=1e6, max_step=5e6)
    st = r.stats
    assert r.status == "success" and r.success and r.message
    assert st["n_accepted"] == r.steps.size == r.state.n_steps
    assert st["n_rejected"] > 0 and st["n_steps"] == st["n_accepted"] + st["n_rejected"]
    # rk12: one evaluation at each accepted state (the first included) plus one per trial
    assert st["n_evaluations"] == op.n_evals == st["n_accepted"] + st["n_steps"]
    rf = integrate(SyntheticOperator(n=121), np.zeros(121), 1e7, "rk23", rtol=0.03, atol=1.2e-5,
                   first_step=1e6, max_step=5e6)
    # rk23, FSAL: 3 new evaluations per trial plus the first
    assert rf.stats["n_evaluations"] == 1 + 3 * rf.stats["n_steps"]


def test_max_steps_status_or_error():
    F = lambda d, w: np.full(S.size, 1e-11)  # noqa: E731
    r = integrate(F, np.zeros(S.size), D, "euler", step=D / 10, max_steps=3, throw=False)
    assert r.status == "max_steps" and not r.success and "max_steps = 3" in r.message
    assert r.steps.size == 3 and r.distance[-1] == pytest.approx(0.3 * D, rel=1e-12)
    with pytest.raises(ConvergenceError, match="max_steps"):
        integrate(F, np.zeros(S.size), D, "euler", step=D / 10, max_steps=3)
    with pytest.raises(ParameterError, match="max_steps"):
        integrate(F, np.zeros(S.size), D, "euler", step=D / 10, max_steps=0)


def test_step_size_collapse_status_without_throw():
    n = {"k": 0}

    def F(d, w):
        n["k"] += 1
        return np.full(S.size, 1e-11 * n["k"])

    r = integrate(F, np.zeros(S.size), D, "rk12", rtol=1e-6, atol=1e-12, first_step=D / 10, min_step=1e3,
                  throw=False)
    assert r.status == "step_size_collapse" and "step size collapsed" in r.message
    assert r.distance[-1] < D and r.w.shape[0] == r.steps.size + 1 and r.state.distance == r.distance[-1]
    assert r.stats["n_evaluations"] == n["k"]


def test_nan_initial_wear_is_a_parameter_error():
    """A NaN in w0 is refused up front (it used to end in a TypeError while formatting the step error)."""
    F = lambda d, w: np.full(S.size, 1e-11)  # noqa: E731
    w0 = np.zeros(S.size)
    w0[3] = np.nan
    for method, kw in (("rk12", {}), ("euler", dict(step=D / 4))):
        with pytest.raises(ParameterError, match="w0"):
            integrate(F, w0, D, method, **kw)
    with pytest.raises(ParameterError, match="w0"):
        integrate(F, np.zeros((2, S.size)), D, "rk12")


def test_non_finite_error_norm_collapses_with_a_clean_message():
    """Rates that overflow the trial state give a NaN error norm (inf / inf): every trial is
    rejected and the StepSizeError says so, with no max_depth_per_step set (its message used
    to format the missing cap and raise TypeError)."""
    F = lambda d, w: np.full(S.size, 1.0e308 if d == 0.0 else 1.7e308)  # noqa: E731
    with np.errstate(over="ignore", invalid="ignore"), pytest.raises(StepSizeError, match="error norm is not finite"):
        integrate(F, np.zeros(S.size), D, "rk12", first_step=D / 10, min_step=1e3)


def test_unknown_integrator_option_is_a_parameter_error():
    with pytest.raises(ParameterError, match="unknown integrator options"):
        integrate(lambda d, w: 0 * w, np.zeros(S.size), D, "rk12", rtoll=1e-3)


def test_step_controller_constants():
    ctl = StepController()
    assert (ctl.safety, ctl.min_factor, ctl.max_factor, ctl.cap_factor) == (0.9, 0.2, 5.0, 0.5)
    assert ctl.factor(0.0, 1) == 5.0 and ctl.factor(1e9, 1) == 0.2
    assert ctl.factor(0.25, 1) == min(5.0, max(0.2, 0.9 * 0.25 ** -0.5))
    # a more cautious controller takes more steps on the same problem
    op = lambda d, w: 1e-10 * np.sin(d / 1e6) ** 2 * np.ones(S.size)  # noqa: E731
    kw = dict(rtol=1e-3, atol=1e-9, first_step=D / 10, max_step=D / 3)
    r0 = integrate(op, np.zeros(S.size), D, "rk12", **kw)
    r1 = integrate(op, np.zeros(S.size), D, "rk12", controller=StepController(safety=0.5), **kw)
    assert r1.steps.size > r0.steps.size


# ---------------------------------------------------------------- the smoothing operator

def test_laplacian_is_conservative_and_second_order():
    s = np.sort(np.concatenate([np.linspace(0, 0.1, 80), np.linspace(0.031, 0.069, 37)]))
    M, K = laplacian(s)
    one = np.ones(s.size)
    assert np.max(np.abs(K @ one)) < 1e-9 * np.max(np.abs(K.diagonal()))
    w = np.cos(2 * np.pi * s / 0.05)
    assert abs(np.sum(K @ w)) < 1e-9 * np.sum(np.abs(K @ w))  # sum(M L w) = 0: volume conserved
    # on a uniform grid, the Laplacian of cos(k s) is -k^2 cos(k s) (interior, 0.5 % at 100 pts/wavelength)
    su = np.linspace(0, 0.1, 2001)
    Mu, Ku = laplacian(su)
    k = 2 * np.pi / 0.02
    wu = np.cos(k * su)
    lap = (Ku @ wu) / Mu.diagonal()
    np.testing.assert_allclose(lap[5:-5], -k * k * wu[5:-5], atol=5e-3 * k * k)


def test_smoothing_damps_short_wavelengths_as_documented():
    """One smoothed step on a cosine mode: damping factor 1 / (1 + eps k^2), eps = ell^2 h / D."""
    s = np.linspace(0, 0.1, 2001)
    lam_w = 0.01
    w0 = 1e-4 * np.cos(2 * np.pi * s / lam_w)
    ell, h, Dt = 2e-3, 1e6, 4e6
    r = integrate(lambda d, w: np.zeros(s.size), w0, h, "smoothed", step=h, s=s, smoothing_length=ell,
                  total_distance=Dt)
    eps = ell ** 2 * h / Dt
    expect = 1.0 / (1.0 + eps * (2 * np.pi / lam_w) ** 2)
    ratio = np.dot(r.w[-1], w0) / np.dot(w0, w0)
    assert abs(ratio - expect) < 2e-3


# ---------------------------------------------------------------- oscillations and convergence

def test_large_explicit_steps_oscillate_adaptive_and_smoothed_do_not():
    """On the wear-coupled synthetic operator, explicit Euler with large steps
    (the amplified-coefficient scheme) builds short-wavelength wear (total
    variation and high-wavenumber energy far above the converged profile);
    the adaptive method and the smoothed method at the same large step do not,
    and the adaptive result converges as the tolerance tightens."""
    Dd = 3e7
    kw = dict(n=121)
    s = SyntheticOperator(**kw).s
    ref = integrate(SyntheticOperator(**kw), np.zeros(s.size), Dd, "rk12", rtol=5e-3, atol=5e-6,
                    first_step=1e5, max_step=5e6).w[-1]
    euler = integrate(SyntheticOperator(**kw), np.zeros(s.size), Dd, "euler", step=Dd / 10).w[-1]
    smooth = integrate(SyntheticOperator(**kw), np.zeros(s.size), Dd, "smoothed", step=Dd / 10, s=s,
                       smoothing_length=5e-3).w[-1]
    runs = {}
    for rtol, atol in ((0.1, 4e-5), (0.03, 1.2e-5), (0.01, 4e-6)):
        runs[rtol] = integrate(SyntheticOperator(**kw), np.zeros(s.size), Dd, "rk12", rtol=rtol, atol=atol,
                               first_step=1e6, max_step=5e6).w[-1]
    adapt = runs[0.03]
    tv = {k: total_variation(v) for k, v in dict(ref=ref, euler=euler, smooth=smooth, adapt=adapt).items()}
    hf = {k: high_wavenumber_energy(s, v, 0.006) for k, v in
          dict(ref=ref, euler=euler, smooth=smooth, adapt=adapt).items()}
    # a single hollow has TV = 2 max(w); oscillations add to it
    assert tv["ref"] < 2.1 * ref.max()
    assert tv["euler"] > 2.5 * tv["ref"]
    assert tv["adapt"] < 1.1 * tv["ref"] and hf["adapt"] < 3 * hf["ref"] + 1e-4
    assert tv["smooth"] < 0.5 * tv["euler"] and hf["smooth"] < 0.1 * hf["euler"]
    # convergence of the worn profile with the tolerance
    errs = [float(np.max(np.abs(runs[r] - ref))) for r in (0.1, 0.03, 0.01)]
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 0.02 * ref.max()


# ---------------------------------------------------------------- the wear operator's options

def test_wear_operator_options_are_the_stages_parameters():
    """Every option a WearOperator passes on is a keyword of the stage it goes to; an
    unknown one (or a device in the stage options) is a ParameterError, not dropped."""
    import inspect

    from railwear.geometry import TrackSetup, WheelRailGeometry
    from railwear.profiles import s1002, uic60
    from railwear.wear import mean_wear_power
    from railwear.wheelset import WheelsetModel, WheelsetParams

    for names, callee in ((GEOMETRY_OPTIONS, WheelRailGeometry), (MODEL_OPTIONS, WheelsetModel),
                          (POWER_OPTIONS, mean_wear_power)):
        params = inspect.signature(callee).parameters
        assert set(names) <= set(params), (callee, set(names) - set(params))
    args = (s1002(), uic60(), TrackSetup(), WheelsetParams(), 40.0, EnergyLaw())
    op = WearOperator(*args, geometry_kw={"grid": 2e-4}, model_kw={"n_y": 41}, power_kw={"t_max": 0.5})
    assert op.geometry_kw == {"grid": 2e-4} and op.circumference == 2 * math.pi * TrackSetup().r0
    for key in ("geometry_kw", "model_kw", "power_kw"):
        with pytest.raises(ParameterError, match="unknown keys"):
            WearOperator(*args, **{key: {"no_such_option": 1}})
    with pytest.raises(ParameterError, match="device="):
        WearOperator(*args, power_kw={"device": "cpu"})


# ---------------------------------------------------------------- wear laws

def test_energy_law_units():
    law = EnergyLaw(beta=5.3e-9, density=7800.0)
    assert law.volume_coefficient == pytest.approx(5.3e-9 / 7800.0, rel=1e-15)
    assert law.depth_rate(np.array([1e4]))[0] == pytest.approx(1e4 * 5.3e-9 / 7800.0, rel=1e-15)
    with pytest.raises(ParameterError):
        EnergyLaw(beta=-1.0)


def test_usfd_function_published_values():
    """Burstow (2004) R8T: 5.3 Tg/A below 10.4 N/mm^2, 55.0 up to 77.2, 61.9 Tg/A - 4778.7 above
    (monotone envelope at the rounded break). In its mild region the law is the energy law with
    beta = 5.3 ug/(m mm^2) / (N/mm^2) = 5.3e-9 kg/J."""
    u = USFDTGamma()
    np.testing.assert_allclose(u.wear_rate(np.array([0.0, 5.0, 10.0])), [0.0, 26.5, 53.0], rtol=1e-12)
    np.testing.assert_allclose(u.wear_rate(np.array([20.0, 70.0])), [55.12, 55.12], rtol=1e-12)
    np.testing.assert_allclose(u.wear_rate(np.array([100.0])), [61.9 * 100 - 4778.7], rtol=1e-12)
    x = np.linspace(0, 200, 4001)
    assert np.all(np.diff(u.wear_rate(x)) >= 0)
    V, C = 30.0, 2 * math.pi * 0.46
    P = np.array([1e2, 1e3, 5e3])  # mild regime on the 12 mm nominal patch
    tg = P * C / u.patch_length / V * 1e-6
    assert np.all(tg < 10.4)
    np.testing.assert_allclose(u.depth_rate(P, V, C), EnergyLaw(beta=5.3e-9).depth_rate(P), rtol=1e-12)


def test_kth_map_regions():
    k = ArchardKTH()
    H = k.hardness
    np.testing.assert_allclose(k.coefficient([1e9, 1e9, 1e9, 1e9], [0.1, 0.3, 0.69, 1.0]),
                               [k.k2, k.k3, k.k3, k.k4])
    assert k.coefficient(0.9 * H, 0.1) == k.k1
    # Archard: depth rate = k p v / H
    assert k.local_depth_rate(1e9, 0.1) == pytest.approx(k.k2 * 1e9 * 0.1 / H, rel=1e-14)
    # in the mild region, on the nominal patch it is an energy law with beta = k rho / (mu H)
    C = 2 * math.pi * 0.46
    P = np.array([100.0, 300.0])
    beta_eq = k.k2 * k.density / (k.mu * H)
    np.testing.assert_allclose(k.depth_rate(P, 30.0, C), EnergyLaw(beta=beta_eq, density=k.density).depth_rate(P),
                               rtol=1e-12)


class _Saturating:
    """dw/dd = r (1 - w / w_sat), uniform on S (exact: w = w_sat (1 - exp(-r d / w_sat))), that
    cannot be evaluated on a profile deeper than w_fail > w_sat: ConvergenceError there, as the
    wheelset operator raises where the mean power of a trial profile does not converge. The
    solution never gets there; a long explicit trial step does."""

    w_sat, w_fail, r = 1e-3, 1.05e-3, 1e-9

    def __init__(self):
        self.failures = 0

    def __call__(self, d, w):
        if float(np.max(w)) > self.w_fail:
            self.failures += 1
            raise ConvergenceError(f"no converged mean on a profile {1e3 * float(np.max(w)):.3g} mm deep")
        return self.r * (1.0 - w / self.w_sat)


@pytest.mark.parametrize("method", ["rk12", "rk23"])
def test_a_trial_the_operator_fails_on_is_retried_shorter(method):
    """The first trial steps (D/3) predict profiles 3.3 mm deep, where the operator fails; the
    integrator retries them shorter (as a rejection) and follows the exact solution. The
    problem contracts (dF/dw < 0), so the global error is at most the sum of the local errors,
    each at most atol + rtol w_sat: the bound checked at every state (measured: 0.24 rtol w_sat
    at the worst state for rk12 in 69 steps, 4.1 for rk23 in 11)."""
    F = _Saturating()
    rtol, atol = 1e-3, 1e-7
    r = integrate(F, np.zeros(S.size), D, method, rtol=rtol, atol=atol, first_step=D / 3, max_step=D / 3)
    assert r.success and F.failures >= 1
    assert r.stats["n_rejected"] >= F.failures
    exact = F.w_sat * (1.0 - np.exp(-F.r * r.distance / F.w_sat))
    bound = r.stats["n_accepted"] * (atol + rtol * F.w_sat)
    assert np.max(np.abs(r.w - exact[:, None])) <= bound
    assert np.all(r.w <= F.w_fail)


def test_an_operator_that_fails_at_every_trial_collapses_the_step_with_its_cause():
    """Failing at every trial state (not at the start), the step shrinks to min_step and the
    StepSizeError names the operator, quoting its failure, which is also its cause."""
    n = {"k": 0}

    def F(d, w):
        n["k"] += 1
        if d > 0:
            raise ConvergenceError("mean power did not converge within t_max")
        return np.full(S.size, 1e-11)

    with pytest.raises(StepSizeError, match="wear-speed operator.*did not converge within t_max") as info:
        integrate(F, np.zeros(S.size), D, "rk12", first_step=D / 10, min_step=1e3)
    assert isinstance(info.value.__cause__, ConvergenceError)
    assert n["k"] < 20      # 0.5 per retry from D/10 to 1e3 m: 17 trials and the start
