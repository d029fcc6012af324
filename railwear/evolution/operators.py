"""Wear-speed operators ``F(d, w) -> dw/dd`` of the wear evolution: the interface.

An operator maps the running distance ``d`` [m] and the wear depth ``w`` [m]
on the reference grid ``s`` [m] (shape ``(n,)``) to the wear rate ``dw/dd``
[m/m]. Any callable ``F(d, w)`` is one (:func:`as_operator` wraps it); an
object with ``evaluate(d, w) -> Evaluation`` also reports the power and the
dissipated energy, for the mass balance and the power history, and
diagnostics (equivalent conicity, contact positions).

* :class:`PowerOperator` -- base class: a power model ``power(d, w)`` plus a
  wear law gives ``F = law.depth_rate(P_w) / V``.
* :class:`railwear.evolution.WearOperator` -- the real chain: worn profile -> contact geometry
  -> wheelset model -> time-mean frictional power -> wear law
  (:mod:`railwear.evolution.wear_operator`).
* :class:`railwear.evolution.SyntheticOperator` -- a cheap, wear-coupled stand-in (a hunting
  wheel on an elastic foundation) for tests and sweeps
  (:mod:`railwear.evolution.synthetic`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, ParameterError

__all__ = ["Evaluation", "PowerOperator", "as_operator", "checked_rate"]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One evaluation of the wear-speed operator at ``(d, w)``.

    Attributes
    ----------
    rate : ndarray, shape (n,)
        Wear rate ``dw/dd`` [m/m] on the reference grid.
    energy_rate : ndarray, shape (n,), or None
        Frictional energy dissipated per unit wheel-surface area per metre run
        [J/m^2/m] (= power density / V).
    power : ndarray, shape (n,), or None
        Time-mean frictional power per unit wheel-surface area [W/m^2].
    info : dict
        Diagnostics (scalars, arrays or short strings): e.g. ``conicity`` [-],
        ``contact_s`` [m], ``t_total`` [s], ``converged``. The study runner
        checkpoints all of it.
    """

    rate: np.ndarray
    energy_rate: np.ndarray | None = None
    power: np.ndarray | None = None
    info: dict = field(default_factory=dict)


class _CallableOperator:
    """A plain callable ``F(d, w) -> dw/dd`` seen as an operator (rate only)."""

    def __init__(self, F):
        self._F = F
        self.n_evals = 0

    def evaluate(self, d, w):
        self.n_evals += 1
        r = np.asarray(self._F(d, w), dtype=np.float64)
        return Evaluation(rate=r)


def as_operator(F):
    """An operator with ``evaluate(d, w) -> Evaluation`` for ``F``.

    Parameters
    ----------
    F : callable or operator
        ``F(d, w) -> dw/dd`` (wrapped), or an object with ``evaluate``
        (returned as is).

    Raises
    ------
    ParameterError
        If ``F`` is neither.
    """
    if hasattr(F, "evaluate"):
        return F
    if not callable(F):
        raise ParameterError("the wear-speed operator must be callable F(d, w) or have .evaluate(d, w)")
    return _CallableOperator(F)


def checked_rate(rate, n, where):
    """``rate`` as a float array of shape ``(n,)``; ConvergenceError if it has another shape or is not finite."""
    rate = np.asarray(rate, dtype=np.float64)
    if rate.shape != (n,):
        raise ConvergenceError(f"wear-speed operator returned shape {rate.shape} at {where}, expected ({n},)")
    if not np.all(np.isfinite(rate)):
        raise ConvergenceError(f"wear-speed operator returned NaN/inf at {where}; check the contact "
                               "solution of the worn profile")
    return rate


class PowerOperator:
    """Base class: a power model ``power(d, w) -> (P_w, info)`` plus a wear law.

    ``F(d, w) = law.depth_rate(P_w, V, C) / V`` [m/m] and the energy rate is
    ``P_w / V`` [J/m^2 per metre run], with ``P_w`` [W/m^2] the time-mean
    frictional power per unit wheel-surface area on the reference grid.
    Subclasses set ``s`` (reference grid [m], shape (n,)), ``V`` (speed
    [m/s]), ``circumference`` (rolling circumference [m]) and ``law`` (a
    :class:`railwear.wear.WearLaw`) and implement ``power``.

    Attributes
    ----------
    n_evals : int
        Evaluations so far.
    """

    s: np.ndarray
    V: float
    circumference: float
    law = None

    def __init__(self):
        self.n_evals = 0

    @property
    def n_state(self) -> int:
        """Length of the state ``w``: the reference grid's points."""
        return int(self.s.size)

    def power(self, d, w):  # pragma: no cover - abstract
        """``(P_w [W/m^2], info)`` at distance ``d`` [m] and wear depth ``w`` [m]."""
        raise NotImplementedError

    def evaluate(self, d, w) -> Evaluation:
        """The :class:`Evaluation` at ``(d, w)``; ConvergenceError on a non-finite or misshapen power."""
        w = np.asarray(w, dtype=np.float64)
        P, info = self.power(d, w)
        self.n_evals += 1
        P = np.asarray(P, dtype=np.float64)
        n_state = self.n_state
        if P.shape != (n_state,) or not np.all(np.isfinite(P)):
            raise ConvergenceError(f"mean power on the worn profile at d = {d:.6g} m is not finite or has "
                                   f"the wrong shape {P.shape}")
        cell = info.pop("wear_depth_rate", None)   # the law applied cell by cell (WearOperator cellwise)
        if cell is not None and (np.shape(cell) != (n_state,) or not np.all(np.isfinite(cell))):
            raise ConvergenceError(f"cell-wise wear rate on the worn profile at d = {d:.6g} m is not finite or "
                                   f"has the wrong shape {np.shape(cell)}")
        rate = (self.law.depth_rate(P, self.V, self.circumference) if cell is None
                else np.asarray(cell, dtype=np.float64)) / self.V
        return Evaluation(rate=rate, energy_rate=P / self.V, power=P, info=dict(info))

    def __call__(self, d, w):
        return self.evaluate(d, w).rate
