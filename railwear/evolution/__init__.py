"""Wear evolution of the wheel profile as an ODE in the running distance.

State
-----
The state is the normal wear depth ``w`` [m] (``w >= 0`` removes material) on
the *reference* (new) wheel profile's arc-length grid ``s`` [m]: the worn
profile is ``wheel.offset(w)``, each reference point moved by ``w`` along its
reference normal into the material. The independent variable is the running
distance ``d`` [m] (the time is ``d / V`` at the study's speed ``V``). The
evolution is

    dw/dd = F(d, w),        F = depth rate [m/s] / V,

where the wear-speed operator ``F`` rebuilds the worn profile, its contact
geometry and wheelset model, computes the time-mean frictional power on it and
applies a wear law. Only the wheel wears; the rail stays new.

Modules
-------
* :mod:`~railwear.evolution.operators` -- the wear-speed operators' interface
  (:class:`PowerOperator`, :func:`as_operator` for a plain callable) and
  :class:`Evaluation`; :mod:`~railwear.evolution.wear_operator` -- :class:`WearOperator`
  on the real chain; :mod:`~railwear.evolution.synthetic` -- :class:`SyntheticOperator`
  for tests and sweeps.
* :mod:`~railwear.evolution.collective` -- load collectives: :class:`LoadCase`
  (a running condition and its share of the distance) and
  :class:`CollectiveOperator` (the weighted sum of the cases' wear rates).
* :mod:`~railwear.evolution.integrators` -- the integrators; their independent
  variable (:class:`Variable`: :data:`DISTANCE` in metres by default,
  :data:`PASSAGES` for the rail) names the unit of their steps and messages.
* :mod:`~railwear.evolution.drive` -- :func:`integrate` (an integrator run over
  a distance) and :class:`EvolutionResult`.
* :mod:`~railwear.evolution.tableau` -- Butcher tableaus, the step-size
  controller and the (fixed) floating-point order of the stage sums.
* :mod:`~railwear.evolution.diagnostics` -- quadrature weights, the
  Laplacian of the smoothed method, worn volume, roughness measures.
* :mod:`~railwear.evolution.rail` -- the rail's wear instead: the state on the
  new rail's grid, the traffic in axle passages (or MGT) over a wheel
  population (:class:`RailWearOperator`, :func:`run_rail_study`,
  :func:`rail_measures`; docs/theory/rail_wear.md).

Integrators (``method=``)
-------------------------
* ``"euler"`` -- explicit Euler with a fixed step. A step of ``h`` metres with
  one evaluation of the mean power is the classical "amplified wear
  coefficient" scheme: amplification factor = ``h`` / (distance simulated per
  evaluation). Kept as the naive baseline.
* ``"heun"`` -- Heun's method (explicit trapezoidal RK2), fixed step.
* ``"rk12"`` -- adaptive Heun-Euler embedded pair (orders 2 and 1, 2
  evaluations per step), error control on ``w``.
* ``"rk23"`` -- adaptive Bogacki-Shampine embedded pair (orders 3 and 2, FSAL:
  3 new evaluations per accepted step), error control on ``w``.
* ``"smoothed"`` -- semi-implicit Euler with a regularising (diffusion)
  operator: ``(I - eps_n L) w_{n+1} = w_n + h_n F(d_n, w_n)`` where ``L`` is
  the discrete Laplacian on the arc-length grid (zero-flux ends, conservative
  finite volumes) solved with ``scipy.sparse``. ``eps_n = ell^2 h_n / D``
  (``ell`` = ``smoothing_length`` [m], ``D`` = the study's total distance):
  in the limit of small steps this is ``dw/dd = F + (ell^2/D) d2w/ds2``, whose
  diffusion acting over the whole life damps a wavelength ``lambda`` of ``w``
  by ``exp(-(2 pi ell / lambda)^2)``, so ``2 pi ell`` is the wavelength cutoff;
  at every step, a wavelength ``lambda`` is damped by
  ``1 / (1 + eps_n (2 pi / lambda)^2)``, which is what stabilises large steps.
  Physically, structures shorter than about the contact patch width (several
  mm) cannot be resolved by a mean-power model and are removed by running-in;
  the default ``ell = 3 mm`` of the study config is below the patch width. The
  operator conserves the worn volume exactly (column sums of ``M L`` vanish).

The four explicit methods are Butcher tableaus on one class
(:class:`ExplicitRungeKutta`); ``method=`` also takes an :class:`Integrator`
subclass, e.g. one with another tableau.

All methods cap the wear depth per step: the step is reduced so that
``max |dw| <= max_depth_per_step`` (predicted from the first stage; the
adaptive methods also reject a step whose actual increment exceeds the cap).
Adaptive step control (:class:`StepController`): error ``err = max_i |e_i| /
(atol + rtol max(|w_i|, |w_new_i|))`` (max norm: wear is local), accept when
``err <= 1``, next step ``h * min(5, max(0.2, 0.9 err^(-1/q)))`` with ``q``
the lower order + 1; ``h < min_step`` raises :class:`railwear.StepSizeError`
(the study runner checkpoints first); its message names the binding limit:
the error tolerance (rtol/atol), ``max_depth_per_step`` or the operator: a
:class:`railwear.ConvergenceError` of the operator at a trial stage is a rejected trial,
retried at half its length (docs/theory/evolution.md). :func:`integrate`
can instead return the result so far with its ``status``
(``throw=False``).

Everything is deterministic: the integrator state (:class:`IntegratorState`)
holds everything needed to continue bit-identically (the FSAL stage
included), and is what the study runner checkpoints.
"""

from .diagnostics import cell_weights, high_wavenumber_energy, laplacian, total_variation, worn_volume
from .drive import STATUSES, EvolutionResult, integrate
from .integrators import (
    METHODS,
    RK12,
    RK23,
    ButcherTableau,
    Euler,
    ExplicitRungeKutta,
    Heun,
    Integrator,
    IntegratorState,
    Smoothed,
    StepController,
    StepOutcome,
    Variable,
    DISTANCE,
    PASSAGES,
    make_integrator,
)
from .rail import (GAUGE_FACE_DEPTH, RailMeasures, RailStudyResult, RailWearOperator, mgt_per_passage,
                   rail_measures, rail_study_result, run_rail_study)
from .sides import SIDES, WHEELS, mean_sides, split_sides
from .collective import BALANCED_CANT_LIMIT, CASE_INFO, CollectiveOperator, LoadCase, balanced_superelevation
from .operators import Evaluation, PowerOperator, as_operator
from .synthetic import SyntheticOperator
from .wear_operator import (
    GEOMETRY_OPTIONS,
    MEAN_INFO,
    MEMBER_INFO,
    MODEL_OPTIONS,
    PHASE_POINTS,
    POWER_OPTIONS,
    UNIQUENESS_KW,
    UNIQUENESS_STATES,
    UNIQUENESS_TOL,
    WearOperator,
    phase_window,
)

__all__ = [
    "integrate", "EvolutionResult", "STATUSES", "make_integrator", "METHODS",
    "Integrator", "ExplicitRungeKutta", "Euler", "Heun", "RK12", "RK23", "Smoothed",
    "ButcherTableau", "StepController", "IntegratorState", "StepOutcome", "Variable", "DISTANCE", "PASSAGES",
    "Evaluation", "PowerOperator", "SyntheticOperator", "WearOperator", "as_operator",
    "GEOMETRY_OPTIONS", "MODEL_OPTIONS", "POWER_OPTIONS",
    "UNIQUENESS_STATES", "UNIQUENESS_TOL", "UNIQUENESS_KW", "MEAN_INFO", "MEMBER_INFO", "PHASE_POINTS", "phase_window",
    "CollectiveOperator", "LoadCase", "balanced_superelevation", "BALANCED_CANT_LIMIT", "CASE_INFO",
    "cell_weights", "laplacian", "worn_volume", "total_variation", "high_wavenumber_energy",
    "RailWearOperator", "RailMeasures", "rail_measures", "RailStudyResult", "run_rail_study", "rail_study_result",
    "mgt_per_passage",
    "GAUGE_FACE_DEPTH", "WHEELS", "SIDES", "mean_sides", "split_sides",
]
