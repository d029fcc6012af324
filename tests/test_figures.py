"""What the paper's figures show (railwear.plots): Fig. 1 and Fig. 4 (wheel and rail in
the track frame), Figs. 5-6 (roll and vertical shift over (y, yaw)), Figs. 9-10 (the
hunting wheelset after its transient, flange contact marked) and Fig. 11 (the wear
power over the wheel's life).

The cross-section checks rest on facts nobody here computed: the EN 13715 S1002
flange height (28 mm above the tape circle), the track set-up's gauge (1435 mm
between the gauge points 14 mm below the rail top) and flange-back spacing (1360 mm,
so the S1002 tape circle, 70 mm from the flange back, lies at 750 mm), and the
geometry of a normal (perpendicular to the surfaces it separates).
"""

from __future__ import annotations

import math
import pathlib
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.collections import QuadMesh
from matplotlib.figure import Figure

from railwear import plots
from railwear.errors import ParameterError


@pytest.fixture(scope="module")
def geo():
    from railwear.geometry import TrackSetup, WheelRailGeometry
    from railwear.profiles import s1002, uic60

    return WheelRailGeometry(s1002(), uic60(), TrackSetup(), grid=2e-4)


def _line(ax, gid):
    ln = [a for a in ax.lines if a.get_gid() == gid]
    assert len(ln) == 1, gid
    return np.asarray(ln[0].get_xdata(), float), np.asarray(ln[0].get_ydata(), float)


def _upper_envelope(x, h, xq):
    """Highest height [same unit] of the polyline (x, h) above each xq (NaN where none)."""
    x0, x1, h0, h1 = x[:-1], x[1:], h[:-1], h[1:]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    out = np.full(xq.shape, -np.inf)
    for k in np.flatnonzero(hi > lo):
        m = (xq >= lo[k]) & (xq <= hi[k])
        if np.any(m):
            out[m] = np.maximum(out[m], h0[k] + (h1[k] - h0[k]) * (xq[m] - x0[k]) / (x1[k] - x0[k]))
    return np.where(np.isfinite(out), out, np.nan)


# ---------------------------------------------------------------- Fig. 1


def test_profiles_figure_wheel_stands_on_the_rail(geo):
    """Fig. 1: in the plotted height the wheel lies above the rail everywhere, touches it at
    the contact points, its flange hangs 28 mm below the tape circle inside the gauge."""
    fig = plots.profiles_figure(geo, title="S1002 on UIC60")
    pos = geo.solve(0.0, 0.0)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    for w, ax in enumerate(fig.axes):
        side = ("left", "right")[w]
        wx, wh = _line(ax, f"wheel-{side}")
        rx, rh = _line(ax, f"rail-{side}")
        rail_top = _upper_envelope(rx, rh, wx)
        over = np.isfinite(rail_top)
        gap = wh[over] - rail_top[over]  # [mm]
        # above the rail: a chord of the convex rail lies below it, so no tolerance is needed
        # beyond the 1e-6 mm of rounding
        assert gap.min() > -1e-6, (side, gap.min())
        assert gap.min() < 1e-3  # touching within a micrometre (grid 0.2 mm, contacts refined)
        cx, ch = _line(ax, f"contact-{side}")
        assert cx.size == int(pos.valid[0, w].sum()) >= 1
        o = np.argsort(wx)
        # on the rail; the wheel above it by the contact's gap (0 for the primary contact)
        np.testing.assert_allclose(_upper_envelope(rx, rh, cx), ch, atol=2e-3)
        np.testing.assert_allclose(np.interp(cx, wx[o], wh[o]), ch + 1e3 * pos.gap[0, w, pos.valid[0, w]],
                                   atol=2e-3)
        # S1002: the flange tip 28 mm below the tape circle (EN 13715 h = 28 mm), the wheelset
        # centred and level, the tape circle at the rail top (its height = -dz_reference)
        tip = int(np.argmin(wh))
        assert wh[tip] == pytest.approx(-28.0 - geo.dz_reference() * 1e3, abs=0.01)
        # the flange lies inside the gauge: beyond the gauge point (717.5 mm from the centre)
        sgn = 1.0 if w else -1.0
        assert sgn * wx[tip] < 717.5
        # the rail's gauge point, 14 mm below its top, at half the gauge 1435 mm
        inner = rh > -14.0
        x_inner = (rx[inner].min() if w else -rx[inner].max())
        assert abs(x_inner) == pytest.approx(717.5, abs=0.05)
        # the tape circle at 1360 / 2 + 70 = 750 mm from the track centre
        assert not ax.get_ylabel() or "height" in ax.get_ylabel()
    assert "height above rail top [mm]" == fig.axes[0].get_ylabel()


def test_section_curves_tape_circle_and_roll(geo):
    """The wheel's tape-circle points lie at 750 mm (1360 / 2 + 70 mm) and differ in height
    by 2 e sin(roll) when the wheelset rolls."""
    cur = plots.section_curves(geo, 0.0)
    for w, sgn in ((0, -1.0), (1, 1.0)):
        assert sgn * cur["tape"][w][0] == pytest.approx(0.750, abs=1e-9)
    cur = plots.section_curves(geo, 0.005)
    roll = float(cur["contact"].roll[0])
    (yl, hl), (yr, hr) = cur["tape"]
    assert roll < 0  # the right wheel climbs (positive roll lowers it)
    assert hl - hr == pytest.approx(2 * 0.750 * math.sin(roll), rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------- Fig. 4


@pytest.mark.parametrize("y, yaw", [(0.0, 0.0), (0.0065, 0.0), (-0.005, 0.004)])
def test_wheelset_figure_normals_at_the_contact_angles(geo, y, yaw):
    """Fig. 4: one normal per contact, at the contact angle the geometry reports, and
    perpendicular to the drawn rail surface (within 1 deg: a local fit of the drawn rail)."""
    fig = Figure(figsize=(11, 4))
    ax = fig.add_subplot()
    assert plots.wheelset_figure(geo, y, yaw, ax=ax) is fig
    pos = geo.solve(y, yaw)
    n_normals = 0
    for w, side in enumerate(("left", "right")):
        ang = pos.angle[0, w, pos.valid[0, w]]
        normals = sorted((a for a in ax.texts if str(a.get_gid()).startswith(f"normal-{side}-")),
                         key=lambda a: a.get_gid())
        assert len(normals) == ang.size
        rx, rh = _line(ax, f"rail-{side}")
        for k, a in enumerate(normals):
            (bx, bh), (tx, th) = a.xyann, a.xy
            d = np.array([tx - bx, th - bh])
            d /= np.linalg.norm(d)
            # the normal out of the rail leans toward the flange (the track centre) by the angle
            sgn = 1.0 if w else -1.0
            assert math.atan2(-sgn * d[0], d[1]) == pytest.approx(ang[k], abs=1e-9)
            # perpendicular to the rail drawn under the contact point
            near = np.hypot(rx - bx, rh - bh) < 0.4
            assert near.sum() >= 3
            t = np.polyfit(rx[near], rh[near], 1)[0]
            tan = np.array([1.0, t]) / math.hypot(1.0, t)
            assert abs(np.dot(tan, d)) < math.sin(math.radians(1.0)), (side, k)
            n_normals += 1
        # the contact points lie on the drawn wheel, above the rail by their gap
        wx, wh = _line(ax, f"wheel-{side}")
        cx, ch = _line(ax, f"contact-{side}")
        o = np.argsort(wx)
        np.testing.assert_allclose(np.interp(cx, wx[o], wh[o]), ch + 1e3 * pos.gap[0, w, pos.valid[0, w]],
                                   atol=5e-3)
    assert n_normals == int(pos.valid.sum())
    if y > 0.006:  # a flange contact on the right wheel: a steep normal
        assert pos.angle[0, 1, 0] > 0.3
    assert "roll" in ax.get_title() and ax.get_xlabel() and ax.get_ylabel()


def test_wheelset_sections_figure_rows(geo):
    fig = plots.wheelset_sections_figure(geo, [-0.004, 0.004], title="S1002")
    assert len(fig.axes) == 2 and all("wheelset at y" in a.get_title() for a in fig.axes)
    with pytest.raises(ParameterError):
        plots.wheelset_sections_figure(geo, [])


# ---------------------------------------------------------------- Figs. 5-6


def test_roll_dz_figure_surfaces_over_y_and_yaw(geo):
    """Figs. 5-6: roll and dz as 2-D fields with the table's (y, yaw) shape and values."""
    tab = geo.table(np.linspace(-0.008, 0.008, 17), np.linspace(-0.006, 0.006, 4))
    fig = plots.roll_dz_figure(tab, title="S1002")
    meshes = [c for a in fig.axes for c in a.collections if isinstance(c, QuadMesh) and c.get_gid()]
    assert [m.get_gid() for m in meshes] == ["surface-roll", "surface-dz"]
    for m, name in zip(meshes, ("roll", "dz")):
        arr = np.asarray(m.get_array())
        assert arr.shape == (17, 4)
        np.testing.assert_allclose(arr, tab.field(name) * 1e3)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "wheelset lateral shift y [mm]" and "yaw" in ax.get_ylabel()
    assert ax.get_xlim() == pytest.approx((-8.0, 8.0)) and ax.get_ylim() == pytest.approx((-6.0, 6.0))
    # one axis on its own
    f2 = Figure()
    a2 = f2.add_subplot()
    assert plots.geometry_field_figure(tab, "dz", ax=a2) is f2
    with pytest.raises(ParameterError, match="yaw"):
        plots.geometry_field_figure(geo.table(np.linspace(-0.004, 0.004, 5), [0.0]), "roll")
    with pytest.raises(ParameterError):
        plots.geometry_field_figure(tab, "radius")


# ---------------------------------------------------------------- Figs. 9-10


def _fake_run(t_end=3.0, V=60.0):
    """A run with contacts: the right wheel in flange contact (angle 1.0 rad, loaded) where
    y > 5 mm, the left where y < -5 mm; the transient is a growing sine."""
    t = np.linspace(0.0, t_end, 1501)
    y = 6e-3 * np.sin(2 * np.pi * 4.0 * t) * np.minimum(1.0, t / 1.0)
    psi = 3e-3 * np.cos(2 * np.pi * 4.0 * t)
    n = t.size
    angle = np.full((n, 2, 2), 0.05)
    valid = np.zeros((n, 2, 2), bool)
    valid[:, :, 0] = True
    N = np.where(valid, 5e4, 0.0)
    for w, m in ((1, y > 5e-3), (0, y < -5e-3)):
        valid[m, w, 1] = True
        angle[m, w, 1] = 1.0
        N[m, w, 1] = 3e4
    # a steep contact that carries no load is no flange contact
    angle[:, 0, 1] = np.where(valid[:, 0, 1], angle[:, 0, 1], 1.2)
    return SimpleNamespace(t=t, y=y, psi=psi, V=V, angle=angle, valid=valid, normal_force=N)


def test_hunting_and_phase_show_only_the_motion_after_the_transient():
    res = _fake_run()
    fl = plots.flange_contact(res)
    assert fl.shape == (res.t.size, 2)
    np.testing.assert_array_equal(fl[:, 1], res.y > 5e-3)
    np.testing.assert_array_equal(fl[:, 0], res.y < -5e-3)
    t_tr = 1.2
    fig = plots.plot_hunting(res, t_transient=t_tr)
    axs = fig.axes
    assert len(axs) == 3
    for ax in axs:
        for ln in ax.lines:
            x = np.asarray(ln.get_xdata(), float)
            if x.size > 2:  # data lines (not the threshold line)
                assert x.min() >= t_tr - 1e-12
    assert "1.2 s transient" in fig.get_suptitle()
    tx, ty = _line(axs[0], "flange-right")
    after = res.t >= t_tr
    np.testing.assert_allclose(tx, res.t[after & (res.y > 5e-3)])
    np.testing.assert_allclose(ty, 1e3 * res.y[after & (res.y > 5e-3)])
    # phase plot: the samples after the transient, flange contacts marked
    f2 = Figure()
    ax = f2.add_subplot()
    assert plots.plot_phase(res, t_transient=t_tr, ax=ax) is f2
    traj = [ln for ln in ax.lines if ln.get_label() == "trajectory"][0]
    np.testing.assert_allclose(traj.get_xdata(), 1e3 * res.y[after])
    np.testing.assert_allclose(traj.get_ydata(), 1e3 * res.psi[after])
    lx, _ = _line(ax, "flange-left")
    assert lx.size == int(np.sum(after & (res.y < -5e-3)))
    assert "1.2 s transient" in ax.get_title()
    with pytest.raises(ParameterError, match="transient"):
        plots.plot_phase(res, t_transient=5.0)
    # a run without contact data still draws (no marks)
    bare = SimpleNamespace(t=res.t, y=res.y, psi=res.psi, V=60.0)
    assert len(plots.plot_hunting(bare, t_transient=t_tr).axes) == 2


def _fake_bogie_run():
    """A bogie run (BogieSimulationResult) whose leading wheelset is :func:`_fake_run` and whose
    trailing wheelset runs at half its shift and yaw, never in flange contact."""
    from railwear.wheelset import BogieSimulationResult

    a = _fake_run()
    n = a.t.size
    states = np.zeros((n, 12))
    states[:, 0], states[:, 1] = a.y, a.psi
    states[:, 4], states[:, 5] = 0.5 * a.y, 0.5 * a.psi
    valid = np.stack([a.valid, a.valid & np.array([True, False])])
    angle = np.stack([a.angle, np.full_like(a.angle, 0.05)])
    N = np.stack([a.normal_force, np.where(valid[1], 5e4, 0.0)])
    z = np.zeros((2, n, 2, 2))
    zs = np.zeros((2, n))
    return BogieSimulationResult(V=a.V, t=a.t, states=states, valid=valid, creepages=np.zeros((2, n, 2, 2, 3)),
                                 normal_force=N, creep_force=np.zeros((2, n, 2, 2, 3)), s_wheel=z, y_wheel=z,
                                 angle=angle, radius=z, a=z, b=z, roll=zs, P_diss=zs, P_drive=zs, s_rail=z), a


def test_hunting_and_phase_of_a_bogie_draw_both_wheelsets_labelled():
    """A bogie's run: the hunting and phase figures draw the leading and the trailing wheelset,
    each labelled, each line the wheelset's own motion after the transient; the flange marks
    are the leading wheelset's (the trailing one never flanges here)."""
    run, lead = _fake_bogie_run()
    t_tr = 1.2
    after = run.t >= t_tr
    fig = plots.plot_hunting(run, t_transient=t_tr)
    ax_y, ax_psi, ax_angle = fig.axes
    for ax, field in ((ax_y, lead.y), (ax_psi, lead.psi)):
        lines = {ln.get_label(): ln for ln in ax.lines}
        np.testing.assert_allclose(lines["leading wheelset"].get_ydata(), 1e3 * field[after])
        np.testing.assert_allclose(lines["trailing wheelset"].get_ydata(), 0.5e3 * field[after])
    tx, ty = _line(ax_y, "flange-leading-right")
    np.testing.assert_allclose(ty, 1e3 * lead.y[after & (lead.y > 5e-3)])
    assert not [ln for ln in ax_y.lines if str(ln.get_gid()).startswith("flange-trailing")]
    assert {f"{w} wheelset, {s} wheel" for w in ("leading", "trailing") for s in ("left", "right")} <= \
        {ln.get_label() for ln in ax_angle.lines}
    assert "bogie" in fig.get_suptitle() and "leading and trailing" in fig.get_suptitle()
    f2 = plots.plot_phase(run, t_transient=t_tr)
    ax = f2.axes[0]
    lines = {ln.get_label(): ln for ln in ax.lines}
    np.testing.assert_allclose(lines["leading wheelset"].get_xdata(), 1e3 * lead.y[after])
    np.testing.assert_allclose(lines["trailing wheelset"].get_ydata(), 0.5e3 * lead.psi[after])
    assert "trajectory" not in lines and "leading and trailing" in ax.get_title()
    _line(ax, "flange-leading-left")


def test_stage_figures_of_a_bogie_study_draw_both_wheelsets(tmp_path, monkeypatch):
    """A bogie study (vehicle.model = "bogie"): its stage figures' hunting and phase plots are of
    the bogie's run, both wheelsets labelled (leading, trailing) in every one of them; the run is
    the bogie's (the two wheelsets' motions differ). The geometry figures (the same for a
    wheelset and a bogie) are left out here to keep the test short."""
    from railwear.cli import geometry as cgeometry
    from railwear.cli.plot import stage_figures
    from railwear.study import read_results, run_study

    cfg = dict(study={"distance": 20.0}, vehicle={"model": "bogie"}, wheel={"resample": 1.0},
               geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
               dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3},
               contact={"nx": 8, "ny": 8}, output={"figures": False, "stage_figures": False})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")           # the short means part (not the point here)
        res = run_study(cfg, outdir=tmp_path / "study", progress=False, device="cpu")
    drawn = {}

    def save(fig, path, **kw):
        drawn[pathlib.Path(path).name] = fig
        return pathlib.Path(path)

    monkeypatch.setattr(plots, "save_figure", save)
    monkeypatch.setattr(cgeometry, "draw_geometry", lambda *a, **k: [])
    stage_figures(read_results(res.path), tmp_path / "figs")
    names = ("hunting_initial.png", "phase_initial.png", "hunting_final.png", "phase_final.png")
    assert set(names) <= set(drawn)
    for name in names:
        fig = drawn[name]
        labels = [ln.get_label() for ax in fig.axes for ln in ax.lines]
        assert labels.count("leading wheelset") >= 1 and labels.count("trailing wheelset") >= 1, name
        assert "trajectory" not in labels and "lateral shift" not in labels, name
    ax_y = drawn["hunting_initial.png"].axes[0]
    y = {ln.get_label(): np.asarray(ln.get_ydata()) for ln in ax_y.lines}
    assert y["leading wheelset"].shape == y["trailing wheelset"].shape
    assert np.max(np.abs(y["leading wheelset"] - y["trailing wheelset"])) > 1e-3   # > 1 µm apart: two bodies


# ---------------------------------------------------------------- Fig. 11


def _fake_results(n=7, ns=50):
    s = np.linspace(0.0, 0.1, ns)
    d = np.linspace(0.0, 3e6, n)
    P = np.outer(1.0 + np.arange(n), np.exp(-((s - 0.05) / 0.01) ** 2)) * 1e4
    P[3] = np.nan  # a record without power
    conv = np.array([1, 1, 0, 1, 1, 0, 1], float)[:n]
    return {"s": s, "distance": d, "power": P, "info": {"converged": conv},
            "attrs": {"circumference_m": 2 * math.pi * 0.46}}


def test_wear_power_figure_one_point_per_recorded_state():
    r = _fake_results()
    fig = Figure()
    ax = fig.add_subplot()
    assert plots.fig_wear_power(r, ax=ax) is fig
    x, yv = _line(ax, "wear-power")
    assert x.size == r["distance"].size  # one point per recorded state
    np.testing.assert_allclose(x, r["distance"] / 1e3)
    expect = np.trapezoid(r["power"], r["s"], axis=1)
    ok = np.isfinite(expect)
    np.testing.assert_allclose(yv[ok], expect[ok])
    assert np.isnan(yv[3])
    labels = [ln.get_label() for ln in ax.lines]
    assert "converged mean" in labels and "not converged" in labels
    conv = [ln for ln in ax.lines if ln.get_label() == "converged mean"][0]
    assert len(conv.get_xdata()) == 5
    assert "[W/m]" in ax.get_ylabel() and ax.get_xlabel() == "distance run [km]"
    # nothing recorded: a note, no error
    empty = {**r, "power": np.zeros((0, 50)), "distance": np.zeros(0), "info": {}}
    assert plots.fig_wear_power(empty).axes[0].texts
    # the study figures include it
    assert "wear_power.png" in plots.study_figures.__doc__


def test_power_map_log_scale_where_the_states_peaks_span_decades():
    """A wheel that runs in (peaks falling 10,000-fold over its life) is drawn on a logarithmic
    scale three decades deep, so that its later life shows; a life whose peaks stay within
    POWER_MAP_LOG_RANGE keeps the linear scale from zero."""
    from matplotlib.colors import LogNorm

    s = np.linspace(0.0, 0.1, 51)
    d = np.linspace(0.0, 1e8, 6)
    bump = np.exp(-((s - 0.05) / 0.01) ** 2)
    run_in = {"s": s, "distance": d, "power": np.array([1e6 * bump * 10.0 ** (-0.8 * i) for i in range(6)])}
    steady = {"s": s, "distance": d, "power": np.array([1e6 * bump * (1.0 + 0.1 * i) for i in range(6)])}
    for r, is_log in ((run_in, True), (steady, False)):
        fig = plots.fig_power_map(r)
        mesh = [c for c in fig.axes[0].collections if isinstance(c, QuadMesh)][0]
        assert isinstance(mesh.norm, LogNorm) is is_log
        vmax = float(np.percentile(r["power"][r["power"] > 0], 99.0))
        assert mesh.norm.vmax == pytest.approx(vmax)
        assert mesh.norm.vmin == pytest.approx(vmax * 1e-3 if is_log else 0.0)
        assert ("log scale" in fig.axes[1].get_ylabel()) is is_log
