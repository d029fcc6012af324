"""An integrator run over a distance: :func:`integrate` and its :class:`EvolutionResult`
(statistics, the recorded states and a status, :data:`STATUSES`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConvergenceError, ParameterError, StepSizeError
from .integrators import IntegratorState, _variable, make_integrator
from .operators import as_operator

__all__ = ["integrate", "EvolutionResult", "STATUSES"]


#: Status codes of an :class:`EvolutionResult`.
STATUSES = ("success", "step_size_collapse", "max_steps")


@dataclass(frozen=True, eq=False)
class EvolutionResult:
    """Result of :func:`integrate`.

    Attributes
    ----------
    distance : ndarray, shape (n_rec,)
        Distances [m] of the recorded states (0 and the end of every accepted step).
    w : ndarray, shape (n_rec, n)
        Wear depth [m] of the recorded states.
    steps : ndarray, shape (n_accepted,)
        Accepted steps [m].
    energy : ndarray, shape (n,), or None
        Energy dissipated per unit area [J/m^2] (None without power).
    errors : ndarray, shape (n_accepted,)
        Error norm [-] of each accepted step (nan for fixed-step methods).
    state : IntegratorState
        The last accepted state (a run continues from it).
    stats : dict
        ``n_steps`` (trial steps: accepted + rejected), ``n_accepted``,
        ``n_rejected`` (trials rejected before an accepted step; those of a
        step that collapsed are in ``message``), ``n_evaluations`` (of the
        operator, all trials included).
    status : str
        One of :data:`STATUSES`: ``"success"`` (the whole distance),
        ``"step_size_collapse"`` or ``"max_steps"`` (stopped early).
    message : str
        What happened, in words.
    """

    distance: np.ndarray
    w: np.ndarray
    steps: np.ndarray
    energy: np.ndarray | None
    errors: np.ndarray
    state: IntegratorState
    stats: dict
    status: str = "success"
    message: str = "the whole distance was integrated"

    @property
    def success(self) -> bool:
        return self.status == "success"

    @property
    def n_evals(self) -> int:
        """Operator evaluations (``stats["n_evaluations"]``)."""
        return self.stats["n_evaluations"]

    @property
    def n_rejected(self) -> int:
        """Rejected trial steps (``stats["n_rejected"]``)."""
        return self.stats["n_rejected"]


def integrate(F, w0, distance, method="rk23", *, callback=None, max_steps=None, throw=True,
              **options) -> EvolutionResult:
    """Integrate ``dw/dd = F(d, w)`` from ``w0`` over ``[0, distance]``.

    Parameters
    ----------
    F : callable or operator
        ``F(d, w) -> dw/dd`` [m/m], or an object with ``evaluate(d, w)``
        (:func:`as_operator`).
    w0 : array_like, shape (n,)
        Initial wear depth [m] (finite).
    distance : float
        Distance [m] to run (positive, finite; in the unit of ``variable``).
    method : str or Integrator subclass
        A key of :data:`METHODS` or an :class:`Integrator` subclass.
    callback : callable, optional
        ``callback(outcome)`` after each accepted step (a :class:`StepOutcome`).
    max_steps : int, optional
        Stop after this many accepted steps.
    throw : bool
        True: a step-size collapse raises StepSizeError and reaching
        ``max_steps`` raises ConvergenceError. False: both return the result
        up to the last accepted state, with ``status`` and ``message``.
    **options
        Integrator options (:class:`Integrator`): ``step``, ``rtol``,
        ``atol``, ``first_step``, ``max_step``, ``min_step``,
        ``max_depth_per_step``, ``s``, ``smoothing_length``,
        ``total_distance`` (default ``distance``), ``controller``,
        ``variable`` (the independent variable, default :data:`DISTANCE`: its
        unit is that of ``distance`` and of the steps, and the messages say it).

    Returns
    -------
    EvolutionResult

    Notes
    -----
    For a checkpointed run with records per step see
    :func:`railwear.study.run_study`.
    """
    op = as_operator(F)
    var = _variable(options.get("variable"))
    try:
        distance = float(distance)
    except (TypeError, ValueError):
        raise ParameterError(f"distance (the {var.name}) must be a number of {var.unit}, got {distance!r}") from None
    if not (distance > 0 and math.isfinite(distance)):
        raise ParameterError(f"distance (the {var.name}) must be positive and finite, got {distance} {var.unit}")
    if max_steps is not None and not (isinstance(max_steps, (int, np.integer)) and max_steps >= 1):
        raise ParameterError(f"max_steps must be a positive integer, got {max_steps!r}")
    options.setdefault("total_distance", distance)
    integ = make_integrator(method, **options)
    state = integ.initial_state(w0)
    ds, ws, steps, errs = [0.0], [state.w.copy()], [], []
    energy = None
    status, message = "success", "the whole distance was integrated"
    while state.distance < distance:
        if max_steps is not None and len(steps) >= max_steps:
            status = "max_steps"
            message = (f"stopped after max_steps = {max_steps} accepted steps at {var.at(state.distance)} of "
                       f"{distance:.6g} {var.unit}")
            if throw:
                raise ConvergenceError(f"{message}; raise max_steps or the step size")
            break
        try:
            out = integ.step(op, state, distance)
        except StepSizeError as exc:
            if throw:
                raise
            status, message = "step_size_collapse", str(exc)
            break
        state = out.state
        ds.append(state.distance)
        ws.append(state.w.copy())
        steps.append(out.h)
        errs.append(out.err)
        if out.energy is not None:
            energy = out.energy if energy is None else energy + out.energy
        if callback is not None:
            callback(out)
    stats = {"n_steps": state.n_steps + state.n_rejected, "n_accepted": state.n_steps,
             "n_rejected": state.n_rejected, "n_evaluations": state.n_evals}
    return EvolutionResult(np.array(ds), np.array(ws), np.array(steps), energy, np.array(errs), state, stats,
                           status, message)
