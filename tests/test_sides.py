"""Left and right sides with their own wheel and rail profiles (railwear issue 17).

Every profile is given in the right-hand frame and the left one is mirrored into place
(docs/theory/geometry.md, "Left and right sides"). Checked here:

- a (P, P) pair, and a pair of two equal but separate profiles, give the single-profile
  results bit for bit (the kernels read the same numbers from the stacked tables);
- (A, B) at (y, yaw) equals (B, A) at (-y, -yaw) with left and right swapped, bit for bit on
  the CPU: the left wheel is evaluated as a right wheel of the mirrored position, and every
  step of the roll solve is odd under the mirror;
- an independent hand check of an asymmetric pair: the wheel B = A with a 0.5 mm larger
  radius (z + 0.5 mm everywhere). Held level at y = 0, every station of B lies 0.5 mm lower
  than the same station of A, so B touches, A keeps a 0.5 mm clearance, both touch at the
  point of the symmetric pair and the rolling radius difference is exactly the 0.5 mm; with
  the roll solved each wheel's rolling radius is r0 plus its own profile's z at its contact
  point (the profile's exact z_at, not the engine's tables).
"""

from __future__ import annotations

import numpy as np
import pytest

from railwear import profiles
from railwear.errors import GeometryError
from railwear.geometry import TrackSetup, WheelRailGeometry

C = 5e-4  # radius increase of the wheel B [m]


@pytest.fixture(scope="module")
def pair():
    w = profiles.s1002()
    a = profiles.from_points(w.y, w.z, kind="wheel", name="A")
    a2 = profiles.from_points(w.y, w.z, kind="wheel", name="A")
    b = profiles.from_points(w.y, w.z + C, kind="wheel", name="B")
    # a shorter wheel (the field side cut 10 mm short): a grid of another length
    keep = w.y < w.y.max() - 0.010
    short = profiles.from_points(w.y[keep], w.z[keep], kind="wheel", name="short")
    return dict(a=a, a2=a2, b=b, short=short, rail=profiles.uic60())


Y = np.array([-0.0062, -0.003, 0.0, 0.0011, 0.0045, 0.0071])
YAW = np.array([0.002, -0.004, 0.0, 0.006, 0.0, -0.003])
FIELDS = ("roll", "dz", "delta_r", "clearance", "valid", "gap", "y_wheel", "s_wheel", "y_rail", "s_rail",
          "x_contact", "radius", "angle", "curv_wheel_lat", "curv_wheel_roll", "curv_rail_lat", "y_track", "z_track")


def _equal(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("backend", ["warp", "numpy"])
def test_equal_pair_is_the_single_profile(pair, backend):
    one = WheelRailGeometry(pair["a"], pair["rail"], device="cpu")
    same = WheelRailGeometry((pair["a"], pair["a"]), (pair["rail"], pair["rail"]), device="cpu")
    two = WheelRailGeometry((pair["a"], pair["a2"]), pair["rail"], device="cpu")
    assert same.symmetric and not two.symmetric and two.side_tables[0] is not two.side_tables[1]
    for roll in (True, False):
        ref = one.solve(Y, YAW, roll=roll, backend=backend)
        _equal(same.solve(Y, YAW, roll=roll, backend=backend), ref)
        _equal(two.solve(Y, YAW, roll=roll, backend=backend), ref)
    d1 = one.distance(Y, YAW, 0.001, 0.0, backend=backend)
    d2 = two.distance(Y, YAW, 0.001, 0.0, backend=backend)
    np.testing.assert_array_equal(d1.gap, d2.gap)
    np.testing.assert_array_equal(d1.x, d2.x)


@pytest.mark.parametrize("left, right", [("a", "b"), ("a", "short")])
def test_swapped_pair_is_the_mirror_image(pair, left, right):
    A, B = pair[left], pair[right]
    ab = WheelRailGeometry((A, B), pair["rail"], device="cpu")
    ba = WheelRailGeometry((B, A), pair["rail"], device="cpu")
    for backend in ("warp", "numpy"):
        for roll in (True, False):
            p = ab.solve(Y, YAW, roll=roll, backend=backend)
            m = ba.solve(-Y, -YAW, roll=roll, backend=backend)
            np.testing.assert_array_equal(p.roll, -m.roll)
            np.testing.assert_array_equal(p.delta_r, -m.delta_r)
            np.testing.assert_array_equal(p.dz, m.dz)
            np.testing.assert_array_equal(p.y_track, -m.y_track[:, ::-1])
            for name in FIELDS[3:-2]:
                np.testing.assert_array_equal(getattr(p, name), getattr(m, name)[:, ::-1], err_msg=name)
    # the kernels and their numpy reference agree on a pair too (as test_geometry's 1e-10 m)
    w, n = ab.solve(Y, YAW), ab.solve(Y, YAW, backend="numpy")
    np.testing.assert_array_equal(w.valid, n.valid)
    for name in ("roll", "dz", "delta_r", "y_wheel", "y_rail", "radius", "angle", "gap"):
        np.testing.assert_allclose(getattr(w, name), getattr(n, name), rtol=0, atol=1e-10, err_msg=name)
    dw = ab.distance(Y, YAW, 0.001, 0.0)
    dn = ab.distance(Y, YAW, 0.001, 0.0, backend="numpy")
    np.testing.assert_allclose(dw.gap, dn.gap, rtol=0, atol=1e-12)
    assert dw.s_wheel.shape == (2, dw.gap.shape[-1])


def test_larger_wheel_gives_the_radius_difference(pair):
    A, B, rail = pair["a"], pair["b"], pair["rail"]
    sym = WheelRailGeometry(A, rail, device="cpu")
    geo = WheelRailGeometry((A, B), rail, device="cpu")
    r0 = geo.setup.r0
    # level at y = 0: B touches, A has the clearance C, the contact points are the symmetric pair's
    lv, ls = geo.solve(0.0, roll=False), sym.solve(0.0, roll=False)
    np.testing.assert_allclose(lv.delta_r, C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lv.clearance[0], [C, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(lv.y_wheel[0, :, 0], ls.y_wheel[0, :, 0], rtol=0, atol=1e-9)
    # rolled: each rolling radius from the wheel's own profile at its contact point (z_at: the
    # profile's spline, independent of the engine's grid; agreement to the grid's Hermite error)
    g = geo.solve(np.array([0.0, 0.002, -0.002]), 0.0)
    assert np.all(np.abs(g.delta_r) > 1e-4)
    for w, prof in ((0, A), (1, B)):
        z = np.array([prof.z_at(np.array([yw]))[0] for yw in g.y_wheel[:, w, 0]])
        np.testing.assert_allclose(g.radius[:, w, 0], r0 + z, rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.delta_r, g.radius[:, 1, 0] - g.radius[:, 0, 0], rtol=0, atol=1e-15)
    # the larger right wheel rolls the wheelset: its right side rises (negative roll)
    assert g.roll[0] < -0.5 * C / 1.5


def test_bad_pairs_raise(pair):
    with pytest.raises(GeometryError, match="pair"):
        WheelRailGeometry((pair["a"], pair["b"], pair["a"]), pair["rail"], device="cpu")
    with pytest.raises(GeometryError, match=r"wheel \(left\)"):
        WheelRailGeometry((pair["rail"], pair["a"]), pair["rail"], device="cpu")
    with pytest.raises(GeometryError, match=r"rail \(right\)"):
        WheelRailGeometry(pair["a"], (pair["rail"], pair["a"]), TrackSetup(), device="cpu")


# ---------------------------------------------------------------------------
# stage 2: a left curve is the mirrored right curve, bit for bit
# ---------------------------------------------------------------------------


def test_left_curve_is_the_mirrored_right_curve_bit_for_bit():
    """S1002/UIC60 (two-point contacts, contact jumps), Shen-Hedrick-Elkins, batched kernel:
    a left curve run from -q0 is the right curve run from q0 with every sign flipped, bit for
    bit, over the whole trajectory and in the contacts (left and right wheels swapped).

    Why equality holds: the geometry table is exactly odd under the mirror (the geometry
    solve is, test_geometry.py::test_mirror_symmetry, and the table's lateral and yaw grids
    are exactly symmetric, ``y[-1-i] == -y[i]``); the bilinear weights of a mirrored point are
    the mirrored weights bit for bit (each from both of its cell's nodes) and the four corners
    are summed as two pairs of opposite corners; the generalised forces are summed per wheel
    and then left + right. Every sum the mirror reorders has two terms, and two-term sums
    commute exactly in IEEE arithmetic; every other operation sees exactly negated inputs.
    The step-size controller reads the error norm, which is even, so both runs take the same
    steps. A tangent-track row (its own mirror image from a mirrored start) is in the batch.
    """
    from railwear.wheelset import WheelsetModel, WheelsetParams
    from railwear.wheelset.batch import batch_engine
    from railwear.wheelset.params import Curve

    geo = WheelRailGeometry(profiles.s1002(), profiles.uic60(), TrackSetup(), device="cpu")
    model = WheelsetModel(geo, WheelsetParams(), contact_law="she", y_max=0.008, n_y=41, n_yaw=3)
    right, left = Curve(800.0, "right", 0.06), Curve(800.0, "left", 0.06)
    q0 = np.array([0.0011, -0.0007, 0.004, 0.002])
    V = 30.0
    eng = batch_engine(model)
    d = eng.derivatives(np.array([q0, -q0]), V, [right, left])
    np.testing.assert_array_equal(d[0, :4], -d[1, :4])
    res = eng.run(V, (0.0, 0.25), np.array([q0, -q0, q0, -q0]), dt_out=0.01, rtol=1e-8,
                  curve=[right, left, None, None])
    assert all(s == "finished" for s in res.status)
    assert np.abs(res.states[0, :, 0]).max() > 1e-3                 # the wheelset runs into the curve
    np.testing.assert_array_equal(res.states[0], -res.states[1])
    np.testing.assert_array_equal(res.states[2], -res.states[3])
    np.testing.assert_array_equal(res.n_steps[0], res.n_steps[1])
    for name in ("normal_force", "s_wheel", "radius", "angle", "a", "b"):
        a = getattr(res, name)
        np.testing.assert_array_equal(a[0], a[1][:, ::-1], err_msg=name)
    np.testing.assert_array_equal(res.roll[0], -res.roll[1])
    np.testing.assert_array_equal(res.P_diss[0], res.P_diss[1])


# ---------------------------------------------------------------------------
# stage 3: study.wheels = "each"
# ---------------------------------------------------------------------------

FAST = dict(integrator={"rtol": 0.1, "atol": 0.02}, study={"distance": 20.0, "wheels": "each"}, wheel={"resample": 1.0},
            geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
            dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3,
                      "initial_state": [0.0, 0.0, 0.0, 0.0], "ensemble": 0},
            contact={"nx": 8, "ny": 8})
CURVE = {"radius": 250.0, "direction": "right", "speed": 90.0}


def _evaluate(values):
    from railwear.study import build_operator, load_config

    op = build_operator(load_config(values), device="cpu")
    op.uniqueness_at = ()
    return op, op.evaluate(0.0, np.zeros(op.n_state))


def _shares(op, P):
    """Each wheel's share of its power on the flange side of y_wheel = -8 mm (the flange root: the
    centred S1002 wheel's second contact lies at -7.7 mm, railwear/wheelset/table.py)."""
    e = P.reshape(2, -1) * np.gradient(op.s)
    return e[:, op.wheel.y < -0.008].sum(axis=1) / e.sum(axis=1)


def test_each_wheel_wears_on_its_own_in_a_right_curve():
    """R = 250 m at 25 m/s without cant (2.5 m/s^2 unbalanced, outward = to the left): the wheelset
    runs out to the left; the outer (left) wheel carries its power at the flange root, the inner
    (right) wheel on its field-side tread (measured: shares 1.0 and 0.0; the thresholds leave room).
    The mean of the two wheels is the 'mean' study's power: the same patches, each wheel summed on
    its own, then averaged (round-off)."""
    op, ev = _evaluate({**FAST, "case": [CURVE]})
    n = op.s.size
    assert op.n_state == 2 * n and ev.power.shape == ev.rate.shape == (2 * n,)
    outer, inner = _shares(op, ev.power)
    assert outer > 0.9 and inner < 0.01, (outer, inner)
    assert ev.info["case_wheel_power"].shape == (1, 2, n) and ev.info["case_power"].shape == (1, n)
    for k in ("flange_thickness", "flange_height", "diameter_loss"):
        assert np.isfinite(ev.info[f"{k}_left"]) and np.isfinite(ev.info[f"{k}_right"])
    _, mean = _evaluate({**FAST, "study": {"distance": 20.0}, "case": [CURVE]})
    np.testing.assert_allclose(0.5 * (ev.power[:n] + ev.power[n:]), mean.power, rtol=1e-12,
                               atol=1e-12 * mean.power.max())
    # the left curve is its mirror image: the wheels swap their roles
    _, lev = _evaluate({**FAST, "case": [{**CURVE, "direction": "left"}]})
    np.testing.assert_allclose(lev.power[:n], ev.power[n:], rtol=1e-9, atol=1e-9 * ev.power.max())
    np.testing.assert_allclose(lev.power[n:], ev.power[:n], rtol=1e-9, atol=1e-9 * ev.power.max())


def test_each_wheel_wears_alike_on_tangent_track():
    """Tangent track, the symmetric pair, the centred start: the wheelset stays centred (its own
    mirror image, bit for bit in the dynamics, test_left_curve_is_the_mirrored_right_curve...),
    so both wheels wear alike; the left wheel's patches are mirrored onto the profile in the
    accumulation, whose sums may differ in the last bits: 1e-12 relative."""
    op, ev = _evaluate(FAST)
    n = op.s.size
    P = ev.power.reshape(2, n)
    assert P.max() > 0
    np.testing.assert_allclose(P[0], P[1], rtol=1e-12, atol=1e-12 * P.max())
    assert ev.info["flange_thickness_left"] == pytest.approx(ev.info["flange_thickness_right"], rel=1e-12)


@pytest.mark.parametrize("change, key", [
    (dict(study={"wheels": "mean"}, wheel={"left": "s1002", "right": "s1002"}), "wheel.left"),
    (dict(study={"wheels": "each"}, vehicle={"model": "bogie"}), "vehicle.model"),
    (dict(study={"wheels": "each"}, integrator={"method": "smoothed"}), "integrator.method"),
    (dict(study={"wheels": "each", "wear": "rail"}), "study.wear"),
    (dict(study={"wheels": "each"}, operator={"kind": "synthetic"}), "operator.kind"),
    (dict(study={"wear": "rail"}, rail={"left": "uic60"}), "rail.left"),
    (dict(study={"wheels": "both"}), "study.wheels"),
    (dict(study={"wheels": "each"}, wheel={"right": "no_such_wheel.txt"}), "wheel.right"),
])
def test_bad_side_configs_raise(change, key):
    from railwear.errors import ConfigError
    from railwear.study import load_config

    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(change)


#: the 'each' study in the right curve: three heun steps of 20 km (seven evaluations)
EACH_STUDY = {**FAST, "study": {"distance": 60.0, "wheels": "each"}, "case": [CURVE],
              "output": {"stage_figures": False}, "integrator": {"method": "heun", "step": 20.0,
                                                                 "max_depth_per_step": 1.0}}


def _run_quietly(cfg, out, **kw):
    import warnings

    from railwear.study import run_study

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the short window's averaging warnings
        return run_study(cfg, outdir=out, progress=False, device="cpu", **kw)


@pytest.fixture(scope="module")
def each_cfg(tmp_path_factory):
    """EACH_STUDY with a new left wheel of its own (wheel.left: S1002 from a file, mm to 1e-9 mm)."""
    from railwear.study import load_config

    left = tmp_path_factory.mktemp("wheels") / "s1002_left.csv"
    profiles.save(profiles.s1002(), left)
    return load_config({**EACH_STUDY, "wheel": {**FAST["wheel"], "left": str(left)}})


@pytest.fixture(scope="module")
def each_run(each_cfg, tmp_path_factory):
    return _run_quietly(each_cfg, tmp_path_factory.mktemp("each"))


def test_each_study_writes_both_wheels(each_run):
    """A three-step study with study.wheels = 'each' in the right curve: study.h5 holds both wheels'
    depths, powers and energies (history/w_sides, energy_sides, wheel 0 left) and their means as
    history/w and energy; the outer wheel wore more at its flange root; the measures per side; both
    new wheels (wheel.left of its own) among the reference profiles."""
    import h5py

    from railwear.study import read_results

    res = each_run
    r = read_results(res.path)
    n = r["s"].size
    with h5py.File(res.path) as f:
        ws = f["history/w_sides"][...]
        assert [f["history/w_sides"].dims[i][0].name for i in range(3)] == ["/history/distance", "/wheel",
                                                                             "/history/s"]
        assert f["history/power_sides"].shape == ws.shape
        assert [f["energy_sides"].dims[i][0].name for i in range(2)] == ["/wheel", "/s"]
        es = f["energy_sides"][...]
        assert "flange_thickness_left" in f["history/info"] and "flange_thickness_right" in f["history/info"]
        assert f["reference/wheel_left_y"].shape == f["reference/wheel_y"].shape == (n,)
    assert ws.shape == (4, 2, n) and r["w"].shape == (4, n) and es.shape == (2, n) and r["energy"].shape == (n,)
    np.testing.assert_allclose(r["w"][-1], 0.5 * (ws[-1, 0] + ws[-1, 1]), rtol=1e-15, atol=0)
    np.testing.assert_allclose(r["energy"], 0.5 * (es[0] + es[1]), rtol=1e-15, atol=0)
    root = np.asarray(r["reference"]["wheel_y"]) < -0.008
    assert ws[-1, 0][root].max() > 10 * max(ws[-1, 1][root].max(), 1e-12)
    assert res.n_steps == 3 and res.n_evals == 7


def _datasets(path):
    """{name: array} of every dataset of an HDF5 file."""
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def test_each_study_is_checkpointed_and_resumes_bit_identically(each_cfg, each_run, tmp_path, monkeypatch):
    """The 'each' study interrupted (as a Ctrl-C would) at its 6th operator evaluation, inside its
    third step: the checkpoint (base file after the first step, one journal record for the second)
    holds both wheels' states (2 n); resumed, the run ends with study.h5 datasets bit-identical to
    the uninterrupted run's (CPU: every stage is deterministic)."""
    from railwear.evolution import CollectiveOperator
    from railwear.study import CHECKPOINT_NAME, journal_path, read_results
    from railwear.study.checkpoint import load_checkpoint

    cfg = each_cfg
    real, count = CollectiveOperator.evaluate, [0]

    def evaluate(self, d, w):
        if count[0] >= 5:
            raise KeyboardInterrupt("interrupted by the test")
        count[0] += 1
        return real(self, d, w)

    out = tmp_path / "interrupted"
    with monkeypatch.context() as m:
        m.setattr(CollectiveOperator, "evaluate", evaluate)
        with pytest.raises(KeyboardInterrupt):
            _run_quietly(cfg, out)
    ck = out / CHECKPOINT_NAME
    assert ck.exists() and journal_path(ck).stat().st_size > 0
    ref = read_results(each_run.path)
    n = ref["s"].size
    state, hist = load_checkpoint(ck, cfg)
    assert state.distance == 40e3 and state.w.shape == (2 * n,) and hist.energy.shape == (2 * n,)
    assert [w.shape for w in hist.w] == [(2 * n,)] * 2 and "wheel_left_y" in hist.reference
    sides = _datasets(each_run.path)["history/w_sides"]   # the states at 0 and 20 km, both wheels, as recorded
    np.testing.assert_array_equal(np.reshape(hist.w, (2, 2, n)), sides[:2])
    assert _datasets(ck)["history/w_sides"].shape == (1, 2, n)   # the base file (the journal adds the rest)
    res = _run_quietly(cfg, out, resume=True)
    assert res.n_evals == each_run.n_evals and not ck.exists()
    a, b = _datasets(each_run.path), _datasets(res.path)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes(), f"{k} differs"


def test_wheels_of_different_lengths_share_one_point_count(tmp_path):
    """A new left wheel shorter than the right one (S1002 cut 4 mm short at its field side): with
    wheel.resample > 0 both wheels lie on the finer one's number of intervals, each evenly over
    its own length (spacing at most wheel.resample, the right one's exactly as resampled alone), so
    a study with wheels = "each" builds; with wheel.resample = 0 and files of unequal point counts
    the config error names wheel.left."""
    from railwear.errors import ConfigError
    from railwear.study import load_config
    from railwear.study.build import _profiles

    full = profiles.s1002().resampled(1e-4)
    keep = full.y < full.y.max() - 4e-3
    short = tmp_path / "s1002_short.csv"
    profiles.save(profiles.from_points(full.y[keep], full.z[keep], kind="wheel", name="short"), short)
    cfg = load_config({**FAST, "wheel": {"resample": 1.0, "left": str(short)}})
    (left, right), _ = _profiles(cfg)
    alone = profiles.s1002().resampled(1e-3)
    assert left.n == right.n == alone.n and left.length < right.length - 3e-3
    np.testing.assert_allclose(np.diff(right.s), alone.length / (alone.n - 1), rtol=1e-9)
    np.testing.assert_allclose(np.diff(left.s), left.length / (left.n - 1), rtol=1e-9)
    assert np.diff(left.s).max() <= 1e-3 + 1e-12
    op, ev = _evaluate({**FAST, "wheel": {"resample": 1.0, "left": str(short)}})
    assert op.n_state == 2 * right.n and np.all(np.isfinite(ev.power)) and ev.power.max() > 0
    cut = tmp_path / "s1002_cut.csv"
    profiles.save(profiles.from_points(full.y[keep][::3], full.z[keep][::3], kind="wheel", name="cut"), cut)
    right_file = tmp_path / "s1002_full.csv"
    profiles.save(full, right_file)
    with pytest.raises(ConfigError, match=r"wheel\.left"):
        _profiles(load_config({**FAST, "wheel": {"resample": 0.0, "left": str(cut), "right": str(right_file)}}))
