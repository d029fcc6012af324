"""Building a study's stages from its config: the profiles, the wheelset parameters and the
wear law, the track set-up and grids of the chain, the wear-speed operator (one running
condition, a load collective, or the synthetic stand-in) and the integrator
(used by :func:`railwear.study.run_study` and the rail study)."""

from __future__ import annotations

from .. import profiles
from ..errors import ConfigError
from ..evolution import CollectiveOperator, SyntheticOperator, WearOperator, make_integrator
from ..geometry import TrackSetup
from ..wear import make_law
from ..wheelset import WheelsetParams
from .cases import build_cases
from .config import StudyConfig, averaging_of, bogie_params

__all__ = ["build_law", "case_laws", "chain_options", "build_operator", "build_integrator"]


def _vehicle(cfg: StudyConfig) -> WheelsetParams:
    """The wheelset parameters of a config (keys it leaves out keep WheelsetParams' defaults)."""
    return WheelsetParams(**{k: cfg.si("vehicle", k) for k in cfg["vehicle"] if k != "model"})


def build_law(cfg: StudyConfig, mu=None):
    """The wear law of a config (``wear.law``; the KTH law takes the friction coefficient ``mu``,
    default ``vehicle.mu``)."""
    w = cfg["wear"]
    if w["law"] == "energy":
        return make_law("energy", beta=cfg.si("wear", "beta"), density=cfg.si("wear", "density"))
    if w["law"] == "archard_kth":
        mu = float(_vehicle(cfg).mu if mu is None else mu)
        return make_law("archard_kth", k1=w["k1"], k2=w["k2"], k3=w["k3"], k4=w["k4"],
                        hardness=cfg.si("wear", "hardness"), mu=mu, pressure=cfg.si("wear", "pressure"),
                        patch_length=cfg.si("wear", "patch_length"), density=cfg.si("wear", "density"))
    return make_law("usfd", patch_length=cfg.si("wear", "patch_length"), density=cfg.si("wear", "density"))


def _wheel(cfg: StudyConfig, name):
    """The wheel profile ``name`` (a standard one or a file) of a config, as given (not resampled)."""
    return profiles.s1002() if name == "s1002" else profiles.load(name, kind="wheel", units=cfg["wheel"]["units"])


def _resampled(wheel, ds):
    """``wheel`` on a uniform arc-length grid of spacing at most ``ds`` [m] (``wheel.resample``; 0 keeps it)."""
    return wheel.resampled(ds) if ds and ds > 0 else wheel


def _rail(cfg: StudyConfig, name):
    """The rail profile ``name`` (a standard one or a file) of a config."""
    if name == "uic60":
        return profiles.uic60()
    if name in ("60e1", "rail_60e1"):
        return profiles.rail_60e1()
    return profiles.load(name, kind="rail", units=cfg["rail"]["units"])


def _sides(cfg: StudyConfig, sec, make):
    """One profile of ``[sec]`` for both sides, or the (left, right) pair where ``sec.left`` or
    ``sec.right`` is given (the other side ``sec.profile``); each file read once."""
    t = cfg[sec]
    names = [t.get("left") or t["profile"], t.get("right") or t["profile"]]
    if names[0] == names[1]:
        return make(cfg, names[0])
    return make(cfg, names[0]), make(cfg, names[1])


def _profiles(cfg: StudyConfig):
    """The (resampled) wheel and the rail profile of a config: each one profile, or a (left, right)
    pair where the config gives the sides their own (``wheel.left``, ``rail.right``, ...)."""
    given = _sides(cfg, "wheel", _wheel)
    ds = cfg.si("wheel", "resample")
    pair = isinstance(given, tuple)
    wheel = tuple(_resampled(w, ds) for w in given) if pair else _resampled(given, ds)
    if pair and wheel[0].n != wheel[1].n:
        if not (ds and ds > 0):
            raise ConfigError(f"wheel.left: the two new wheels have {wheel[0].n} and {wheel[1].n} points on their "
                              "wear grids; wheels that wear on their own grids need the same count (files of equal "
                              "point counts with wheel.resample = 0, or a wheel.resample > 0)")
        # wheels of different arc lengths: both on the finer one's number of intervals, each evenly
        # over its own length (spacings at most wheel.resample)
        n = max(w.n for w in wheel) - 1
        wheel = tuple(w.resampled(w.length / n) for w in given)
    return wheel, _sides(cfg, "rail", _rail)


def case_laws(cfg: StudyConfig, cases, law=None) -> list:
    """The wear law of each load case: ``law`` (default :func:`build_law`'s) where the case keeps the
    vehicle's friction, else the config's law at the case's ``mu`` (the KTH law carries it)."""
    law = build_law(cfg) if law is None else law
    return [law if c.mu is None else build_law(cfg, mu=c.mu) for c in cases]


def chain_options(cfg: StudyConfig):
    """(TrackSetup, geometry options, wheelset-model options) of a config: the track set-up and
    the grids of the contact geometry and of the wheelset's contact table."""
    setup = TrackSetup(**{k: cfg.si("track", k) for k in ("gauge", "gauge_depth", "rail_inclination",
                                                           "flange_back_spacing", "r0")})
    g = cfg["geometry"]
    geometry_kw = {"grid": cfg.si("geometry", "grid")}
    model_kw = {k: cfg.si("geometry", k) for k in ("y_max", "n_y", "yaw_max", "n_yaw") if g[k] is not None}
    return setup, geometry_kw, model_kw


def build_operator(cfg: StudyConfig, device=None):
    """The wear-speed operator of a config (``operator.kind``: "wheelset" or "synthetic").

    A wheelset config with ``[[case]]`` tables gives a :class:`railwear.evolution.CollectiveOperator`
    of its load cases (:mod:`railwear.study.cases`), else a :class:`railwear.evolution.WearOperator`
    at ``study.speed`` on tangent track. ``vehicle.model = "bogie"`` runs Cooperrider's bogie of the
    ``[bogie]`` parameters (:func:`railwear.study.config.bogie_params`) on the ``[vehicle]`` wheelsets.

    ``device``: Warp device of the chain's kernels (None: Warp's default device). The
    wheelset operator checks at the study's start and end (``uniqueness_at``) that its time
    mean does not depend on the wheelset's initial state
    (:meth:`railwear.evolution.WearOperator.uniqueness_check`); :func:`run_study` runs each
    check once, on the evaluation of the accepted state there.
    """
    law = build_law(cfg)
    V = cfg.si("study", "speed")
    if cfg["operator"]["kind"] == "synthetic":
        kw = dict(cfg["operator"]["synthetic"])
        kw.setdefault("r0", cfg.si("track", "r0"))
        return SyntheticOperator(law=law, V=V, **kw)
    wheel, rail = _profiles(cfg)
    setup, geometry_kw, model_kw = chain_options(cfg)
    params = _vehicle(cfg)
    # the averaging window of the mean power: "fixed" (the number of chunks never changes
    # with the profile) or "converge" (stop at tol), railwear.wear.Averaging
    power_kw = {"averaging": averaging_of(cfg.values)}
    kw = dict(contact_law=cfg["contact"]["law"], geometry_kw=geometry_kw, model_kw=model_kw, power_kw=power_kw,
              conicity_amplitude=cfg.si("output", "conicity_amplitude"), device=device,
              uniqueness_at=(0.0, cfg.si("study", "distance")), cellwise=cfg["wear"]["cellwise"],
              wheels=cfg["study"]["wheels"])
    if cfg["vehicle"].get("model", "wheelset") == "bogie":
        kw.update(vehicle="bogie", bogie_params=bogie_params(cfg))
    if cfg.values.get("case"):  # a load collective ([[case]]): the weighted sum of the cases' wear rates
        cases = build_cases(cfg)
        return CollectiveOperator(wheel, rail, setup, params, cases, case_laws(cfg, cases, law), **kw)
    return WearOperator(wheel, rail, setup, params, V, law, **kw)


def build_integrator(cfg: StudyConfig, s):
    """The integrator of a config (``integrator.method``) on the reference grid ``s`` [m]."""
    it = cfg["integrator"]
    si = lambda k: cfg.si("integrator", k)  # noqa: E731
    return make_integrator(
        it["method"], step=si("step"), max_depth_per_step=si("max_depth_per_step"), min_step=si("min_step"),
        max_step=si("max_step"), first_step=si("first_step"), rtol=it["rtol"], atol=si("atol"), s=s,
        smoothing_length=si("smoothing_length"), total_distance=cfg.si("study", "distance"),
    )
