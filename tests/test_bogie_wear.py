"""The bogie in the wear chain (railwear.wear.mean_wear_power with a railwear.wheelset.BogieModel,
WearOperator / CollectiveOperator with vehicle="bogie", the study config's vehicle.model and
[bogie]; docs/theory/bogie.md, "The bogie in the wear chain").

References outside the code:

- the S1002 definition (EN 13715 / UIC 510-2, ``railwear/data/s1002_sections.csv``): its flange
  root is the concave run between tread and flange flank, sections C (degree-7 polynomial,
  y = -35 ... -26 mm) and D (the R 13 mm arc, y = -38.43 ... -35 mm); the tread is section B
  (y = -26 ... +32.16 mm). The bands below are those y ranges mapped to the arc length of the
  new profile;
- the known curving of a two-axle bogie with a stiff primary yaw suspension (A. H. Wickens,
  *Fundamentals of Rail Vehicle Dynamics*, 2003, ch. 7; S. Iwnicki (ed.), *Handbook of
  Railway Vehicle Dynamics*, 2006, ch. 8): in a tight curve the leading wheelset runs at an
  angle of attack (of order b/R) on the outer rail's gauge corner, its outer wheel on the
  flange root or flank, while the trailing wheelset runs near the radial position on its
  tread; a single wheelset held near radial runs on the tread;
- exact invariances of the irregular track: a zero irregularity is the ideal track, and a
  constant lateral shift of the track moves a bogie without lateral secondary suspension by
  the same shift.
"""

from __future__ import annotations

import os
import tomllib

import numpy as np
import pytest

from railwear.errors import ConfigError, ParameterError
from railwear.evolution import CollectiveOperator, WearOperator, balanced_superelevation
from railwear.geometry import TrackSetup, WheelRailGeometry
from railwear.profiles import s1002, uic60
from railwear.study import build_operator, load_config
from railwear.track import Irregularities, TrackInput
from railwear.wear import BOGIE_ENSEMBLE_REGION, FLANGE_ANGLE, mean_wear_power
from railwear.wheelset import BogieModel, BogieParams, Curve, WheelsetModel, WheelsetParams, bogie_batch_engine

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: S1002 sections (y [m] in the profile frame): flange root C + D, tread B
FLANGE_ROOT_Y = (-38.426669071e-3, -26.0e-3)
TREAD_Y = (-26.0e-3, 32.15796e-3)
#: contact angle [rad] above which a contact on S1002 lies beyond the tread: the slope at the
#: tread's flange-side end (y = -26 mm, the B/C boundary) is 0.238 rad, at y = -30 mm 0.35 rad
ROOT_ANGLE = 0.3
#: the short averaging of these tests (a steady curve settles within the transient)
SHORT = dict(averaging="fixed", t_transient=1.0, t_chunk=0.5, t_max=1.0, dt_sample=0.002, nx=8, ny=8)


@pytest.fixture(scope="module")
def models():
    wheel = s1002().resampled(0.5e-3)
    geo = WheelRailGeometry(wheel, uic60(), TrackSetup(), device="cpu")
    ws = WheelsetModel(geo, WheelsetParams(), contact_law="she")
    return ws, BogieModel(ws)


def _band(wheel, y_range):
    """The arc-length range [m] of the new profile over the lateral range ``y_range`` [m]."""
    return tuple(np.interp(y_range, wheel.y, wheel.s))


def _in(x, band):
    return band[0] <= x <= band[1]


def _r500():
    V = 30.0        # the route's R 500 case: 108 km/h, balanced cant cut to 160 mm
    return V, Curve(500.0, "right", balanced_superelevation(500.0, V))


# ---------------------------------------------------------------- the bogie on the irregular track
def test_bogie_on_a_zero_track_is_the_ideal_track_bit_for_bit(models):
    """A zero irregularity is the ideal track in the bogie's kernel: states and contact fields
    bit for bit (CPU)."""
    _, bg = models
    z = TrackInput.from_samples(0.5, alignment=np.zeros(801), cross_level=np.zeros(801))
    eng = bogie_batch_engine(bg)
    q0 = np.tile([3e-3, 0.0, 0.0, 0.0], 3)
    a = eng.run(40.0, (0.0, 0.3), q0, dt_out=2e-3)
    b = eng.run(40.0, (0.0, 0.3), q0, dt_out=2e-3, track=z, x0=12.0)
    for f in ("states", "W_diss", "normal_force", "creepages", "s_wheel", "s_rail"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_constant_shift_moves_a_bogie_without_secondary_lateral_spring(models):
    """With no lateral secondary stiffness (k_sy = k_ss = 0) a track shifted by c carries the
    bogie shifted by c exactly as the ideal track carries it: the right-hand sides of the
    kernel and of the scalar path agree to round-off (1e-9 of each component's range)."""
    ws, _ = models
    bg = BogieModel(ws, BogieParams(k_sy=0.0, k_ss=0.0))
    c = 2.0e-3
    sh = TrackInput.from_samples(0.5, alignment=np.full(801, c))
    rng = np.random.default_rng(3)
    Q = np.tile(rng.uniform(-4e-3, 4e-3, (8, 1)), (1, 12)) * np.tile([1.0, 0.5, 10.0, 10.0], 3)
    Qs = Q + np.tile([c, 0.0, 0.0, 0.0], 3)
    eng = bogie_batch_engine(bg)
    d0 = eng.derivatives(Q, 40.0)[:, :12]
    d1 = eng.derivatives(Qs, 40.0, track=sh, x=50.0)[:, :12]
    assert np.all(np.abs(d1 - d0) <= 1e-9 * np.abs(d0).max(axis=0) + 1e-15)
    np.testing.assert_allclose(bg.rhs(0.2, Qs[0], 40.0, track=sh, x0=50.0), bg.rhs(0.2, Q[0], 40.0),
                               rtol=1e-9, atol=1e-12)


def test_leading_wheelset_runs_two_semi_wheelbases_ahead(models):
    """On a track the leading wheelset reads the track 2 b ahead of the trailing one: with the
    frame centred, the leading wheelset's accelerations at bogie position x equal (bit for bit)
    the trailing wheelset's at x + 2 b in the same state; and the kernel's derivatives on an
    ERRI track equal the scalar path's (the reference) within 1e-9 of each component's range."""
    _, bg = models
    tr = Irregularities.erri("low").realise(200.0, 0.25, seed=11)
    eng = bogie_batch_engine(bg)
    qa = np.array([2e-3, 1e-3, 0.05, -0.02])
    A = np.concatenate([qa, np.zeros(8)])            # the state on the leading wheelset
    B = np.concatenate([np.zeros(4), qa, np.zeros(4)])  # the same state on the trailing one
    x, two_b = 40.0, 2.0 * bg.params.b
    dA = eng.derivatives(A, 40.0, track=tr, x=x)[0]
    dB = eng.derivatives(B, 40.0, track=tr, x=x + two_b)[0]
    np.testing.assert_array_equal(dA[2:4], dB[6:8])
    rng = np.random.default_rng(1)
    Q = rng.uniform(-3e-3, 3e-3, (5, 12)) * np.tile([1.0, 0.5, 10.0, 10.0], 3)
    xs = rng.uniform(10.0, 150.0, 5)
    d = eng.derivatives(Q, 40.0, track=tr, x=xs)[:, :12]
    ref = np.array([bg.rhs(0.0, q, 40.0, track=tr, x0=xi) for q, xi in zip(Q, xs)])
    assert np.all(np.abs(d - ref) <= 1e-9 * np.abs(ref).max(axis=0))


def test_bogie_track_must_cover_both_wheelsets(models):
    _, bg = models
    tr = TrackInput.from_samples(0.5, alignment=np.zeros(101))      # 50 m
    with pytest.raises(ParameterError, match="track"):
        bogie_batch_engine(bg).run(40.0, (0.0, 1.2), np.zeros(12), track=tr)   # leading wheelset beyond 50 m


# ---------------------------------------------------------------- the wear power of the bogie
def test_r500_leading_outer_wheel_wears_its_flange_root(models):
    """The route's R 500 m case (30 m/s, balanced cant cut to 160 mm): the bogie's leading
    wheelset runs its outer (left) wheel on the flange root (loaded contact angle above 0.3
    rad, the contact point in S1002 sections C-D) and the power peaks there, for the leading
    wheelset and for the vehicle (the mean over the four wheels); the trailing wheelset's power
    peaks on the tread, and so does a single wheelset's in the same curve."""
    ws, bg = models
    V, curve = _r500()
    wheel = ws.geometry.wheel
    root, tread = _band(wheel, FLANGE_ROOT_Y), _band(wheel, TREAD_Y)
    r = bg.simulate(V, (0.0, 1.5), np.zeros(12), method="dopri5", dt_out=0.01, curve=curve)
    loaded = r.valid & (r.normal_force > 0)              # (2, n_t, 2, K)
    outer = loaded[0, -1, 0]                             # leading wheelset, left wheel: the outer one
    ang = r.angle[0, -1, 0][outer]
    assert ang.max() > ROOT_ANGLE, ang
    assert ang.max() < FLANGE_ANGLE                      # the root, not the flank
    s_main = r.s_wheel[0, -1, 0][outer][np.argmax(r.normal_force[0, -1, 0][outer])]
    assert _in(s_main, root), (s_main, root)
    assert np.abs(r.angle[1, -1][loaded[1, -1]]).max() < ROOT_ANGLE   # the trailing wheelset on its treads
    wp = mean_wear_power(bg, V, curve=curve, **SHORT)
    s = wp.s
    Pw = wp.info["wheelset_power"]
    assert Pw.shape == (2, s.size) and wp.info["vehicle"] == "bogie"
    np.testing.assert_allclose(Pw.mean(axis=0), wp.power, rtol=1e-12)
    assert _in(s[np.argmax(Pw[0])], root), s[np.argmax(Pw[0])]
    assert _in(s[np.argmax(wp.power)], root), s[np.argmax(wp.power)]
    assert _in(s[np.argmax(Pw[1])], tread), s[np.argmax(Pw[1])]
    assert wp.info["max_contact_angle"] > ROOT_ANGLE
    single = mean_wear_power(ws, V, curve=curve, **SHORT)
    assert _in(s[np.argmax(single.power)], tread)
    assert single.info["max_contact_angle"] < ROOT_ANGLE


def test_tangent_track_wears_the_tread(models):
    """On tangent track at the route's 70 m/s the bogie's power peaks on the tread, for both
    wheelsets, and no contact reaches the flange root."""
    ws, bg = models
    wp = mean_wear_power(bg, 70.0, **SHORT)
    tread = _band(ws.geometry.wheel, TREAD_Y)
    for P in (wp.power, *wp.info["wheelset_power"]):
        assert _in(wp.s[np.argmax(P)], tread)
    assert wp.info["max_contact_angle"] < ROOT_ANGLE


def test_bogie_states_and_ensemble(models):
    """A state of 4 is each body's; (K, 4) is (K, 12) tiled, bit for bit; an ensemble draws
    (K, 12) states inside BOGIE_ENSEMBLE_REGION; bad shapes name initial_state."""
    _, bg = models
    kw = dict(averaging="fixed", t_transient=0.2, t_chunk=0.2, t_max=0.4, dt_sample=0.004, nx=6, ny=6)
    Q4 = np.array([[3e-3, 0.0, 0.0, 0.0], [1e-3, 1e-3, 0.0, 0.0]])
    a = mean_wear_power(bg, 40.0, initial_state=Q4, **kw)
    b = mean_wear_power(bg, 40.0, initial_state=np.tile(Q4, (1, 3)), **kw)
    np.testing.assert_array_equal(a.members, b.members)
    assert a.initial_states.shape == (2, 12)
    one = mean_wear_power(bg, 40.0, initial_state=np.tile(Q4[0], 3), **kw)
    np.testing.assert_array_equal(one.power, a.members[0])
    e = mean_wear_power(bg, 40.0, ensemble=3, seed=2, **kw)
    reg = np.asarray(BOGIE_ENSEMBLE_REGION)
    Q = e.info["member_initial_state"]
    assert Q.shape == (3, 12) and np.all((Q >= reg[:, 0]) & (Q <= reg[:, 1]))
    for bad in (np.zeros(7), np.zeros((2, 5))):
        with pytest.raises(ParameterError, match="initial_state"):
            mean_wear_power(bg, 40.0, initial_state=bad, **kw)


def test_scipy_engine_runs_the_scalar_bogie(models):
    """engine="scipy" runs the scalar BogieModel (LSODA): in the steady R 500 m curve its mean
    power matches the batched engine's within 2 % (relative L2; both integrate to rtol 1e-3 /
    1e-5, a steady state), and on an irregular track as well (the same realisation enters both)."""
    _, bg = models
    V, curve = _r500()
    kw = dict(SHORT, t_transient=0.6, t_max=0.4, t_chunk=0.4)
    a = mean_wear_power(bg, V, curve=curve, engine="batch", **kw)
    b = mean_wear_power(bg, V, curve=curve, engine="scipy", **kw)
    assert np.linalg.norm(a.power - b.power) / np.linalg.norm(a.power) < 0.02
    tr = Irregularities.erri("low").realise(200.0, 0.25, seed=1)
    c = mean_wear_power(bg, V, curve=curve, engine="batch", track=tr, **kw)
    d = mean_wear_power(bg, V, curve=curve, engine="scipy", track=tr, **kw)
    assert np.linalg.norm(c.power - d.power) / np.linalg.norm(c.power) < 0.02


# ---------------------------------------------------------------- operators and config
def test_config_vehicle_model_and_bogie_section():
    """[vehicle] model and [bogie] keys: the default study's values (and digest) keep no bogie;
    a bogie config round-trips through TOML; errors name the key."""
    base = load_config(None)
    assert "bogie" not in base.values and "model" not in base["vehicle"]
    cfg = load_config({"vehicle": {"model": "bogie", "mu": 0.3}, "bogie": {"k_px": 2.0e6, "b": "1.25 m"}})
    assert cfg["bogie"] == {"k_px": 2.0e6, "b": 1.25} and cfg.digest != base.digest
    assert load_config(tomllib.loads(cfg.to_toml())).digest == cfg.digest
    for raw, key in (({"vehicle": {"model": "tram"}}, "vehicle.model"),
                     ({"bogie": {"k_px": 1e6}}, "bogie.k_px"),
                     ({"vehicle": {"model": "bogie"}, "bogie": {"m_f": -1.0}}, "bogie.m_f"),
                     ({"vehicle": {"model": "bogie"}, "bogie": {"wheelbase": 2.5}}, "bogie.wheelbase")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_config(raw)


def test_route_example_runs_the_bogie():
    """The route example (railwear/data/examples/route.toml) runs the bogie: build_operator gives a CollectiveOperator with
    vehicle "bogie" of the config's BogieParams."""
    cfg = load_config(os.path.join(ROOT, "railwear", "data", "examples", "route.toml"))
    assert cfg["vehicle"]["model"] == "bogie"
    op = build_operator(cfg, device="cpu")
    assert isinstance(op, CollectiveOperator) and op.vehicle == "bogie" and op.bogie_params == BogieParams()


@pytest.mark.filterwarnings("ignore::railwear.errors.RailwearWarning")  # 0.4 s means part: not the point here
def test_wear_operator_with_the_bogie_records_wheelset_power_and_checks_uniqueness(models):
    """A WearOperator of the bogie (tangent, 40 m/s) evaluates with the uniqueness check at
    d = 0 (the states (4,) each body's) and records each wheelset's power."""
    ws, _ = models
    wheel = ws.geometry.wheel
    from railwear.wear import EnergyLaw

    op = WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 40.0, EnergyLaw(), vehicle="bogie",
                      device="cpu", power_kw=dict(SHORT, t_transient=0.4, t_max=0.4, t_chunk=0.2),
                      uniqueness_at=(0.0,), uniqueness_kw={"t_chunk": 0.2})
    ev = op.evaluate(0.0, np.zeros(wheel.s.size))
    assert ev.info["wheelset_power"].shape == (2, wheel.s.size)
    np.testing.assert_allclose(ev.info["wheelset_power"].mean(axis=0), ev.power, rtol=1e-12)
    assert ev.info["uniqueness_initial_state"].shape == (4, 4)
    assert np.all(np.isfinite(ev.info["uniqueness_distance_l2"]))
    with pytest.raises(ParameterError, match="vehicle"):
        WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 40.0, EnergyLaw(), vehicle="tram")
