"""The settings of a time mean over a run (:class:`Averaging`: the mode, the tolerance, the
times, the patches' solvers, the engine and the ensemble), shared by the wheel's
(:func:`railwear.wear.mean_wear_power`) and the rail's (:func:`railwear.wear.rail_wear_per_passage`)
means. Units: s for times, m and rad for the initial state."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import ParameterError, RailwearWarning
from ..units import quantity, quantity_of
from ..wheelset import check_state
from .ensemble import _check_ensemble, _check_seed

__all__ = ["Averaging", "ENGINE_RTOL"]

#: Relative tolerance of the wheelset integration per engine in the wear chain (measured on the
#: default study's model at 170 m/s against a 20 s mean at rtol 1e-8: the converged mean is 0.8 %
#: off with "batch" at 1e-5, 2.7 % with "scipy" at 1e-3, which takes 25 times longer).
ENGINE_RTOL = {"scipy": 1e-3, "batch": 1e-5}

#: Relative change of the running mean below which a "fixed" average stops early
#: (the mean no longer changes: a steady, non-hunting wheelset).
_FIXED_TOL = 1e-12



@dataclass(frozen=True)
class Averaging:
    """How :func:`mean_wear_power` averages the contact power over a run.

    Attributes
    ----------
    averaging : str
        ``"converge"``: stop when the running mean changed less than ``tol``
        over the last chunks (raise if ``t_max`` comes first): the time mean
        of the method, and the default study's. ``"fixed"``: average over
        ``t_max`` (stopping earlier only where the mean no longer changes at
        all), so that the number of chunks does not change with the profile;
        never raises. An approximation: on S1002/UIC60 1:40 with True's
        wheelset at 150-180 m/s (flange hunting) a 1 s window after 0.5 s from
        6 mm differs from the converged mean by 3-11 % (relative L2 over the
        profile) on the new and by 4-10 % on worn profiles
        (``benchmarks/attractors.py --fixed``); where the motion has not
        settled within the transient, or where two attractors coexist, it can
        miss the converged mean by more than an order of magnitude.
    tol : float
        Relative L2 change of the running mean after a chunk [-], in (0, 1)
        ("converge").
    t_transient : float
        Discarded transient [s], >= 0.
    t_chunk : float
        Averaging chunk [s]: the mean is checked after each.
    dt_sample : float
        Sampling interval of the contact states [s], <= ``t_chunk``: one sample in each
        interval, at a golden-ratio fraction of it (stratified in time,
        :func:`railwear.wear.sampling.sample_times`; docs/theory/wear.md, "Sampling in
        time"). The default 1 ms: on S1002/UIC60 1:40 in flange hunting at 153 m/s (57
        samples a cycle) the converged mean of 64 members lies 0.13 % (relative L2) from
        the one sampled every 0.25 ms (``benchmarks/RESULTS.md``, "Stratified samples in
        time").
    t_max : float
        Longest averaging time [s] (the averaging time in "fixed" mode).
    initial_state : tuple
        Initial state (y [m], psi [rad], ydot [m/s], psidot [rad/s]).
    normal : str
        The normal problem of the patches: ``"hertz"`` (default: Hertz's ellipse of
        the contact table's local curvatures, ``B >= A/10``) or ``"numerical"`` (the
        discretised normal problem on the undeformed gap of the actual, worn, wheel
        and rail profiles around each sampled contact point,
        :func:`railwear.contact.numerical_patches`: non-elliptic, conformal and
        two-point contacts as they are, without the clamp; docs/theory/wear.md).
    tangential : str
        The tangential problem of the patches: ``"fastsim"`` or ``"exact"``. On
        numerical patches FASTSIM takes the computed pressure as its bound and
        strip-wise flexibilities (:func:`railwear.contact.strip_flexibilities`).
    solver : str or None
        Deprecated: the former name of ``tangential`` (warns with a
        :class:`railwear.RailwearWarning` and sets ``tangential``; None afterwards).
    bound : str
        FASTSIM's traction bound: ``"elliptic"`` (default: mu times the Hertz
        pressure, CONTACT's advice for wear) or ``"parabolic"`` (Kalker's
        original parabolic bound of the same load). The exact solver bounds the
        traction by mu times its own pressure and ignores it.
    nx, ny : int
        Cells of each Hertz patch along x and y.
    engine : str
        Wheelset integrator: ``"batch"`` (default: the kernel Dormand-Prince
        5(4) of :class:`railwear.wheelset.BatchEngine`, all members of an
        ensemble in one launch per chunk) or ``"scipy"`` (the model's scalar
        path, LSODA: the reference). Over a fixed 2 s window (after 1 s) of
        flange hunting at 153 m/s their means agree within 0.11 % (relative L2 on the profile
        grid) at rtol 1e-8 and 0.6 % at 1e-6.
    ensemble : int or None
        None: one trajectory from ``initial_state``. K >= 1: K trajectories from
        :func:`ensemble_states` (``seed``), each to its own converged mean.
    seed : int
        Seed of the ensemble's initial states.
    """

    averaging: str = quantity("converge", None, "averaging mode: 'converge' (stop at tol) or 'fixed' "
                              "(average over t_max)", choices=("converge", "fixed"))
    tol: float = quantity(0.02, "", "relative L2 change of the running mean that stops the average",
                          bounds=(0.0, 1.0))
    t_transient: float = quantity(2.0, "s", "discarded transient", nonneg=True, bounds=(0.0, 1000.0))
    t_chunk: float = quantity(0.5, "s", "averaging chunk (the mean is checked after each)", positive=True,
                              bounds=(0.0, 100.0))
    dt_sample: float = quantity(1e-3, "s", "sampling interval of the contact states", positive=True,
                                bounds=(1e-6, 10.0))
    t_max: float = quantity(30.0, "s", "longest averaging time (the averaging time when 'fixed')",
                            positive=True, bounds=(0.0, 1000.0))
    initial_state: tuple = quantity((2e-3, 0.0, 0.0, 0.0), "(m, rad, m/s, rad/s)",
                                    "initial state (y, psi, ydot, psidot) of the run")
    normal: str = quantity("hertz", None, "normal problem of the wear power's patches: 'hertz' (the contact "
                           "table's ellipse) or 'numerical' (solved on the actual profiles' gap)",
                           choices=("hertz", "numerical"))
    tangential: str = quantity("fastsim", None, "tangential problem of the wear power's patches: 'fastsim' or "
                               "'exact'", choices=("fastsim", "exact"))
    solver: str | None = quantity(None, None, "deprecated: the former name of tangential",
                                  choices=("fastsim", "exact"))
    bound: str = quantity("elliptic", None, "traction bound of the FASTSIM patches: 'elliptic' (mu times "
                          "the Hertz pressure) or 'parabolic' (Kalker's original)",
                          choices=("elliptic", "parabolic"))
    nx: int = quantity(16, "", "cells of each patch along the rolling direction", positive=True, bounds=(1, 401))
    ny: int = quantity(16, "", "cells of each patch across", positive=True, bounds=(1, 401))
    engine: str = quantity("batch", None, "wheelset integrator: 'scipy' (LSODA, scalar) or 'batch' (kernel "
                           "Dormand-Prince, all ensemble members together)", choices=("scipy", "batch"))
    ensemble: int | None = quantity(None, "", "trajectories from initial states drawn in ENSEMBLE_REGION "
                                    "(None, in a config 0: one trajectory from initial_state)",
                                    bounds=(-1, 65537))
    seed: int = quantity(0, "", "seed of the ensemble's initial states", nonneg=True, bounds=(0, 2**63))

    def __post_init__(self):
        if self.averaging not in ("converge", "fixed"):
            raise ParameterError(f"averaging must be 'converge' or 'fixed', got {self.averaging!r}")
        if not (0 < self.tol < 1):
            raise ParameterError(f"tol must lie in (0, 1), got {self.tol!r}")
        for name in ("t_chunk", "dt_sample", "t_max"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise ParameterError(f"{name} must be > 0 s, got {val!r}")
        if not self.t_transient >= 0:
            raise ParameterError(f"t_transient must be >= 0 s, got {self.t_transient!r}")
        if self.dt_sample > self.t_chunk:
            raise ParameterError("dt_sample must not exceed t_chunk")
        # bounded work per run (the fields' bounds): at most 1000 s of simulated time, 1e5
        # samples per chunk (one batch of patches), 400 x 400 cells per patch
        for f in fields(self):
            if f.name in ("t_transient", "t_chunk", "dt_sample", "t_max"):
                q = quantity_of(f)
                if not q.contains(getattr(self, f.name)):
                    raise ParameterError(f"{f.name} = {getattr(self, f.name)!r} s must lie in {q.interval()} s")
        if self.t_chunk / self.dt_sample > 1e5:
            raise ParameterError(f"dt_sample = {self.dt_sample!r} s gives more than 1e5 samples per chunk of "
                                 f"t_chunk = {self.t_chunk!r} s; raise dt_sample or lower t_chunk")
        if self.solver is not None:
            if self.solver not in ("fastsim", "exact"):
                raise ParameterError(f"solver (now tangential) must be 'fastsim' or 'exact', got {self.solver!r}")
            if self.tangential not in ("fastsim", self.solver):
                raise ParameterError(f"solver = {self.solver!r} and tangential = {self.tangential!r} both given: "
                                     "solver is the former name of tangential; give tangential only")
            warnings.warn(f"solver= is deprecated: the patches' tangential problem is now tangential= "
                          f"(tangential={self.solver!r})", RailwearWarning, stacklevel=4)
            object.__setattr__(self, "tangential", self.solver)
            object.__setattr__(self, "solver", None)
        if self.tangential not in ("fastsim", "exact"):
            raise ParameterError(f"tangential must be 'fastsim' or 'exact', got {self.tangential!r}")
        if self.normal not in ("hertz", "numerical"):
            raise ParameterError(f"normal must be 'hertz' or 'numerical', got {self.normal!r}")
        if self.bound not in ("elliptic", "parabolic"):
            raise ParameterError(f"bound must be 'elliptic' or 'parabolic', got {self.bound!r}")
        for name in ("nx", "ny"):
            val = getattr(self, name)
            try:
                ok = not isinstance(val, bool) and int(val) == val and val >= 2
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ParameterError(f"{name} must be an integer >= 2, got {val!r}")
            if val > 400:
                raise ParameterError(f"{name} = {val!r} cells per patch axis must be at most 400 (FASTSIM and "
                                     "the exact solver converge at 40-100 cells; a batch of finer patches "
                                     "exhausts the memory)")
        # one chunk's patches are solved in one batch, about 70 bytes a cell (measured:
        # 2.9 GB for the 260 patches of 125 samples at 400 x 400 cells)
        cells = int(self.nx) * int(self.ny) * (self.t_chunk / self.dt_sample)
        if cells > 2.5e7:
            raise ParameterError(f"nx x ny x samples per chunk = {int(self.nx)} x {int(self.ny)} x "
                                 f"{self.t_chunk / self.dt_sample:.4g} (t_chunk / dt_sample) exceeds 2.5e7: the "
                                 "batch of one chunk's patches would need more than about 4 GB; lower nx, ny or "
                                 "t_chunk, or raise dt_sample")
        object.__setattr__(self, "initial_state", tuple(float(v) for v in check_state(self.initial_state)))
        if self.engine not in ("scipy", "batch"):
            raise ParameterError(f"engine must be 'scipy' or 'batch', got {self.engine!r}")
        if self.ensemble is not None:
            _check_ensemble(self.ensemble)
        _check_seed(self.seed)


def _averaging(averaging, **given) -> Averaging:
    """The :class:`Averaging` of ``averaging`` (an Averaging, a mode string or None) with the
    keywords in ``given`` that are not None replacing its fields."""
    given = {k: v for k, v in given.items() if v is not None}
    if "solver" in given and "tangential" not in given:     # the deprecated name: replaces the field too
        if given["solver"] not in ("fastsim", "exact"):
            raise ParameterError(f"solver (now tangential) must be 'fastsim' or 'exact', got {given['solver']!r}")
        warnings.warn(f"solver= is deprecated: the patches' tangential problem is now tangential= "
                      f"(tangential={given['solver']!r})", RailwearWarning, stacklevel=3)
        given["tangential"] = given.pop("solver")
    if averaging is None:
        base = Averaging()
    elif isinstance(averaging, Averaging):
        base = averaging
    elif isinstance(averaging, str):
        base = Averaging()
        given.setdefault("averaging", averaging)
    else:
        raise ParameterError(f"averaging must be an Averaging, 'converge' or 'fixed', got {averaging!r}")
    return replace(base, **given) if given else base
