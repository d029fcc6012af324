"""Non-Hertzian patches of the wear loop (railwear.contact.numerical_patches, FASTSIM with
strip-wise flexibilities, mean_wear_power(normal="numerical")).

References: Hertz's solution (railwear.contact.hertz, itself checked against CONTACT's
printed values in test_hertz.py), the load balance of the discretised normal problem, and
the exact (Kalker/CONTACT) tangential solver on the same patches (test_exact.py checks it
against Carter, Cattaneo and CONTACT's output)."""

import warnings

import numpy as np
import pytest

from railwear import ContactWarning, RailwearWarning
from railwear.contact import (
    Patch,
    fastsim,
    gap_from_distance,
    hertz,
    numerical_patches,
    profile_gap,
    solve_exact,
    strip_flexibilities,
)
from railwear.contact.exact.normal import normal_problem
from railwear.profiles import from_points, s1002, uic60

G, NU, MU = 82.03125e9, 0.28, 0.3
E = 2.0 * G * (1.0 + NU)
R_ROLL = 0.46                       # rolling radius [m]: A = 1 / (2 r)


def _arc_profiles(R_wheel, R_rail, half=0.03, n=3001, wheel_gap=None):
    """A wheel and a rail profile touching at y = 0 (s at the middle of each): the rail a crown
    of radius R_rail, the wheel of lateral radius R_wheel (convex > 0) or, with ``wheel_gap``,
    the wheel that leaves the vertical gap ``wheel_gap(y)`` above that rail."""
    y = np.linspace(-half, half, n)
    z_rail = -(R_rail - np.sqrt(R_rail ** 2 - y ** 2))
    if wheel_gap is None:
        z_wheel = -(R_wheel - np.sqrt(R_wheel ** 2 - y ** 2))
    else:
        z_wheel = -z_rail - wheel_gap(y)            # wheel z toward the rail, rail z up: gap = -z_r - z_w
    wheel = from_points(y, z_wheel, kind="wheel", check=False)
    rail = from_points(y, z_rail, kind="rail", check=False)
    return wheel, rail, 0.5 * wheel.length, 0.5 * rail.length


def test_profile_gap_of_two_arcs_is_the_sum_of_their_curvatures():
    """Two circular arcs placed in contact: h(t) = t^2/2 (1/R1 + 1/R2) + O(t^4/R^3) (5e-3
    relative at t = 10 mm on R = 0.3 m); h(0) = 0."""
    wheel, rail, sw, sr = _arc_profiles(1.0, 0.3)
    t = np.linspace(-0.01, 0.01, 41)
    h = profile_gap(wheel, rail, sw, sr, t)[0]
    ref = 0.5 * t ** 2 * (1.0 / 1.0 + 1.0 / 0.3)
    np.testing.assert_allclose(h, ref, rtol=5e-3, atol=1e-9)


def test_profile_gap_is_the_geometry_distance_function_near_the_contact():
    """On S1002/UIC60 1:40 (single tread contacts at y = 3 mm, no yaw) the gap of the profiles
    placed at the geometry's contact point pair equals the geometry engine's distance function
    times the cosine of the contact angle (railwear.contact.gap_from_distance) within 1 % of
    the gap at the window's edge (+-3 b): the two differ by the vertical vs normal distance,
    a second-order effect of the contact angle (2-11 mrad here)."""
    geometry = pytest.importorskip("railwear.geometry")
    w, r = s1002(), uic60()
    g = geometry.WheelRailGeometry(w, r, device="cpu")
    cg = g.solve(np.array([3e-3]), np.array([0.0]))
    d = g.distance(np.array([3e-3]), 0.0, cg.roll, cg.dz)
    for wh in (0, 1):
        k = 0
        assert cg.valid[0, wh, k]
        A = 0.5 * cg.curv_wheel_roll[0, wh, k]
        B = 0.5 * (cg.curv_wheel_lat[0, wh, k] + cg.curv_rail_lat[0, wh, k])
        hz = hertz(A, B, 50e3)
        hg, _, _, _, yy = gap_from_distance(d, 0, wh, cg.s_wheel[0, wh, k], cg.angle[0, wh, k],
                                            cg.radius[0, wh, k], nx=2, ny=41, half_x=1e-4, half_y=3 * float(hz.b))
        hp = profile_gap(w, r, cg.s_wheel[0, wh, k], cg.s_rail[0, wh, k], yy)[0]
        hg = hg[0] - hg[0].min()
        assert np.max(np.abs(hg - hp)) < 1e-2 * np.max(hp)


def test_numerical_normal_problem_on_a_hertzian_gap_reproduces_hertz():
    """Arcs of radii 1.0 m and 0.3 m, rolling radius 0.46 m (B/A = 2.0), N = 60 kN: the
    numerical patch on 32 x 32 cells (refined to the contact's bounding box) gives Hertz's
    area within 4 %, peak pressure within 4 % and approach within 2 % (the discretisation
    error of 26-30 cells across the contact; at 16 x 16 it is about twice that), and carries
    N exactly (1e-10)."""
    wheel, rail, sw, sr = _arc_profiles(1.0, 0.3)
    N = 60e3
    A, B = 1.0 / (2 * R_ROLL), 0.5 * (1.0 + 1.0 / 0.3)
    hz = hertz(A, B, N, E=E, nu=NU)
    res = numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, N, hz.a, hz.b, nx=32, ny=32, G=G, nu=NU)
    sol = res.normal
    assert abs(sol.area[0] / (np.pi * hz.a * hz.b) - 1.0) < 0.04
    assert abs(sol.pressure.max() / hz.p0 - 1.0) < 0.04
    assert abs(sol.approach[0] / hz.approach - 1.0) < 0.02
    assert abs(res.patch.pressure.sum() * res.patch.dx[0] * res.patch.dy[0] / N - 1.0) < 1e-10
    a, b = res.patch.a[0], res.patch.b[0]
    assert abs(a / hz.a - 1.0) < 0.04 and abs(b / hz.b - 1.0) < 0.04
    assert np.all(sol.edge_contact == 0)


def test_conformal_worn_gap_spreads_the_load_beyond_the_hertz_ellipse():
    """A wheel worn to the rail's shape over +-6 mm (the gap stays below 2 um there, then
    opens as 20 (|y| - 6 mm)^2): at the contact point its local lateral curvature sum is
    2B = 4 1/m, so Hertz (A = 1.09, B = 2) puts 60 kN on an ellipse of 81 mm^2. The
    numerical problem carries the load on the whole conformal band, 1.48 times that area
    (more than 1.3 asserted), reaching beyond 5 mm on both sides of the contact point where
    the Hertz ellipse ends at b = 4.2 mm, with the load balance exact (1e-10 relative)."""
    y1, y2 = 1e-3, 6e-3

    def gap(y):
        g = 2.0 * y1 ** 2 * (y / y1) ** 2 / (1.0 + (y / y1) ** 2)
        return g + 20.0 * np.maximum(np.abs(y) - y2, 0.0) ** 2

    wheel, rail, sw, sr = _arc_profiles(None, 0.3, wheel_gap=gap)
    N = 60e3
    A, B = 1.0 / (2 * R_ROLL), 2.0
    hz = hertz(A, B, N, E=E, nu=NU)
    res = numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, N, hz.a, hz.b, nx=24, ny=24, G=G, nu=NU)
    area_h = float(np.pi * hz.a * hz.b)
    assert res.normal.area[0] > 1.3 * area_h
    assert abs(res.patch.pressure.sum() * res.patch.dx[0] * res.patch.dy[0] / N - 1.0) < 1e-10
    # the band is resolved: the contact reaches |t| > 5 mm on both sides
    ins = res.patch.inside[0].any(axis=0)
    assert res.patch.y[0][ins].min() < -5e-3 and res.patch.y[0][ins].max() > 5e-3


def _patch(h, x, y, N):
    s = normal_problem(h[None], np.array([x[1] - x[0]]), np.array([y[1] - y[0]]), N=N, G=G, nu=NU,
                       x=x[None], y=y[None])
    a, b = s.equivalent_semi_axes()
    return Patch(x=s.x, y=s.y, dx=s.dx, dy=s.dy, inside=s.inside, pressure=s.pressure, a=a, b=b, N=s.N)


def _grid(hx, hy, n=40):
    x = np.linspace(-hx, hx, n + 1)
    y = np.linspace(-hy, hy, n + 1)
    return 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1])


#: creepages (xi, eta, phi [rad/m]) from the linear range to near saturation
CREEP = [(1e-4, 0, 0), (1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 0.3), (5e-4, 5e-4, 0.1), (3e-3, 0, 0)]


@pytest.mark.parametrize("shape", ["quartic", "two_lobes"])
def test_strip_fastsim_on_non_elliptic_patches_against_the_exact_solver(shape):
    """FASTSIM with strip-wise flexibilities (bound: the computed pressure) on two
    non-elliptic patches (a flat 'quartic' contact, h = x^2 + 2e4 y^4, and a two-lobed one,
    h = x^2 + 7.5e4 (y^2 - 3.5 mm^2)^2), 40 x 40 cells, N = 80 kN, mu = 0.3, against the exact
    solver on the same patches: forces within 0.10 mu N at every creepage (FASTSIM's own
    deviation on the Hertz ellipse of the same size is up to 0.03 mu N in the transition range,
    test_strip_fastsim_on_the_hertz_ellipse), and the stick/slip division the same on at
    least 80 % of the contact cells (at 3e-3 on the two-lobed patch 81 %; in the linear range
    98 %). At small creepage (1e-4) the forces agree within 8 %: the strip flexibilities
    reproduce Kalker's linear coefficients of the equivalent ellipse, which are not quite the
    patch's own (measured 1.6 % off on the quartic, 5.6 % on the two-lobed patch)."""
    x, y = _grid(7e-3, 9e-3)
    if shape == "quartic":
        h = x[:, None] ** 2 + 2e4 * y[None, :] ** 4
    else:
        h = x[:, None] ** 2 + 7.5e4 * (y[None, :] ** 2 - 3.5e-3 ** 2) ** 2
    N = 80e3
    p = _patch(h, x, y, N)
    ins = p.inside[0]
    for cr in CREEP:
        ex = solve_exact(p, cr, mu=MU, G=G, nu=NU, normal="patch")
        fs = fastsim(p, cr, mu=MU, G=G, nu=NU, bound="pressure", flexibility="strip")
        d = np.hypot(fs.Fx - ex.Fx, fs.Fy - ex.Fy)[0] / (MU * N)
        assert d < 0.10, (cr, d)
        assert np.mean((fs.slip[0] == ex.slip[0])[ins]) > 0.80, cr
        if cr == CREEP[0]:
            assert abs(fs.Fx[0] / ex.Fx[0] - 1.0) < 0.08


def test_strip_fastsim_on_the_hertz_ellipse():
    """On the numerical solution of a Hertz gap (a = 6 mm, b = 4 mm, 80 kN) the strip-wise
    FASTSIM is within 0.03 mu N of the exact solver at every creepage of CREEP, no further than
    Kalker's FASTSIM with one flexibility (the same bound) plus 0.005 mu N; its flexibilities
    reproduce Kalker's linear coefficients: the full-stick forces at 1e-5 creepage equal
    G c^2 C11 xi to the O(dx/a) of the strip discretisation (measured 3.75 % high, 6 %
    allowed: a strip of m cells in stick sums m(m+1)/2 instead of m^2/2 cells' worth of
    traction, the first cell being a full dx from the leading edge, as in CONTACT's scheme
    for a patch given by its pressure; strips of 20-30 cells here)."""
    from railwear.contact import hertz_curvatures, kalker_coefficients

    A, B = hertz_curvatures(6e-3, 4e-3, 80e3, G, NU)
    x, y = _grid(6.9e-3, 4.6e-3)
    p = _patch(A * x[:, None] ** 2 + B * y[None, :] ** 2, x, y, 80e3)
    for cr in CREEP:
        ex = solve_exact(p, cr, mu=MU, G=G, nu=NU, normal="patch")
        fs = fastsim(p, cr, mu=MU, G=G, nu=NU, bound="pressure", flexibility="strip")
        fe = fastsim(p, cr, mu=MU, G=G, nu=NU, bound="pressure")
        d_s = np.hypot(fs.Fx - ex.Fx, fs.Fy - ex.Fy)[0] / (MU * 80e3)
        d_e = np.hypot(fe.Fx - ex.Fx, fe.Fy - ex.Fy)[0] / (MU * 80e3)
        assert d_s < 0.03 and d_s < d_e + 0.005, (cr, d_s, d_e)
    L1, L2, L3 = strip_flexibilities(p, G=G, nu=NU)
    assert L1.shape == (1, 40) and np.all(L1 > 0) and np.all(L3 > 0)
    c11 = kalker_coefficients(p.a / p.b, NU)[0]
    area = p.inside.sum() * p.dx[0] * p.dy[0]
    fs = fastsim(p, (1e-5, 0, 0), mu=MU, G=G, nu=NU, bound="pressure", flexibility="strip")
    assert abs(-fs.Fx[0] / (G * area / np.pi * c11 * 1e-5) - 1.0) < 0.06


def test_strip_flexibility_needs_the_pressure_bound():
    from railwear import ParameterError

    x, y = _grid(7e-3, 5e-3, 16)
    p = _patch(x[:, None] ** 2 + 2 * y[None, :] ** 2, x, y, 50e3)
    with pytest.raises(ParameterError, match="bound='pressure'"):
        fastsim(p, (1e-3, 0, 0), mu=MU, flexibility="strip")
    with pytest.raises(ParameterError, match="flexibility"):
        fastsim(p, (1e-3, 0, 0), mu=MU, flexibility="local")


def test_solver_is_a_deprecated_alias_of_tangential():
    from railwear import ParameterError
    from railwear.wear import Averaging

    with pytest.warns(RailwearWarning, match="tangential"):
        a = Averaging(solver="exact")
    assert a.tangential == "exact" and a.solver is None
    with pytest.raises(ParameterError, match="tangential"):
        Averaging(solver="fastsim", tangential="exact")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Averaging(tangential="exact", normal="numerical").normal == "numerical"


def test_config_contact_section_takes_normal_and_tangential():
    """``[contact] normal, tangential`` make the Averaging; ``solver`` is accepted with a warning."""
    from railwear.study.config import averaging_of, default_config, load_config

    cfg = default_config()
    assert cfg["contact"]["normal"] == "hertz" and cfg["contact"]["tangential"] == "fastsim"
    assert "solver" not in cfg["contact"]
    cfg["contact"].update(normal="numerical", tangential="exact")
    avg = averaging_of(load_config(cfg).values)
    assert (avg.normal, avg.tangential) == ("numerical", "exact")
    old = default_config()
    del old["contact"]["tangential"]
    old["contact"]["solver"] = "exact"
    with pytest.warns(RailwearWarning, match="deprecated"):
        assert averaging_of(load_config(old).values).tangential == "exact"


def _power_case(normal, tangential):
    geometry = pytest.importorskip("railwear.geometry")
    from railwear.wear import mean_wear_power
    from railwear.wheelset import WheelsetModel, WheelsetParams

    geo = geometry.WheelRailGeometry(s1002(), uic60(), geometry.TrackSetup(), device="cpu")
    model = WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=41, n_yaw=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ContactWarning)
        return mean_wear_power(model, 170.0, normal=normal, tangential=tangential, averaging="fixed",
                               initial_state=(6e-3, 0.0, 0.0, 0.0), t_transient=0.0, t_chunk=0.1, t_max=0.2,
                               dt_sample=1e-3, nx=16, ny=16)


def _centroid(wp):
    w = wp.power * np.gradient(wp.s)
    return float(np.sum(w * wp.s) / np.sum(w)), float(np.sum(w))


def test_mean_power_numerical_against_hertz_on_new_profiles():
    """S1002/UIC60 1:40, 170 m/s from 6 mm, 0.2 s sampled every 1 ms (16 x 16 cells), FASTSIM: the
    mean power with normal="numerical" carries the total power of the Hertz one within 10 %
    (measured 6.7 %, and 5.5 % on the same run sampled every 0.25 ms: the same creepages, patches
    of about the Hertz size on the new profiles; 2 ms samples, 100 of them, scatter the ratio by a
    few per cent with the sample instants)
    and puts its centroid on the profile within 3 mm of it (measured 2.2 mm toward the field
    side, against patch half-widths of 3-10 mm). The distributions along the profile
    differ more (relative L2 0.45): the numerical patches of the tread and flange-root contacts
    are not ellipses, and the centred two-point contact is split at the largest gap between
    its points (docs/theory/wear.md)."""
    h = _power_case("hertz", "fastsim")
    n = _power_case("numerical", "fastsim")
    (ch, th), (cn, tn) = _centroid(h), _centroid(n)
    assert abs(tn / th - 1.0) < 0.10
    assert abs(cn - ch) < 3e-3
    assert n.info["normal"] == "numerical" and n.info["n_patches"] == h.info["n_patches"]


@pytest.mark.long
def test_mean_power_numerical_exact_against_hertz_exact():
    """The same with the exact tangential solver on both: totals within 5 % (measured 1.1 %),
    centroids within 3 mm (measured 1.6 mm)."""
    h = _power_case("hertz", "exact")
    n = _power_case("numerical", "exact")
    assert abs(_centroid(n)[1] / _centroid(h)[1] - 1.0) < 0.05
    assert abs(_centroid(n)[0] - _centroid(h)[0]) < 3e-3


def test_patch_command_takes_tangential_and_the_old_solver_option():
    """``railwear patch --tangential exact``; ``--solver`` still works, with a RailwearWarning."""
    import argparse

    from railwear.cli import patch as cli_patch

    p = argparse.ArgumentParser()
    cli_patch.add_arguments(p)
    assert cli_patch._tangential(p.parse_args([])) == "fastsim"
    assert cli_patch._tangential(p.parse_args(["--tangential", "exact"])) == "exact"
    with pytest.warns(RailwearWarning, match="--tangential"):
        assert cli_patch._tangential(p.parse_args(["--solver", "exact"])) == "exact"
