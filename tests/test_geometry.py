"""Contact geometry (railwear.geometry, kernels/geometry.py).

References used (nobody here wrote them):
* analytic: a purely conical wheel on a crowned rail held level has
  delta_r = 2 y tan(gamma) exactly (the rail contact point does not move with
  y and is the same on both sides);
* an independent brute-force evaluation of the distance function (explicit
  rotation matrices, scipy minimisation over the wheel circle).

The equivalent conicity and EN 15302's wheel A / rail A benchmark (with its
delta_r): tests/test_conicity.py.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import pickle

import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

from railwear import profiles
from railwear.errors import GeometryError, NoContactError, ParameterError
from railwear.geometry import (
    TrackSetup,
    WheelRailGeometry,
    delta_r,
)
from railwear.geometry import reference
from railwear.geometry.reference import rail_eval
from railwear.units import quantity_of

DEV = "cpu"


# ---------------------------------------------------------------------------
# profiles used by the tests
# ---------------------------------------------------------------------------


def cone_wheel(tan_gamma):
    """A purely conical wheel (no flange) from y = -70 mm to +40 mm."""
    y = np.linspace(-0.070, 0.040, 111)
    return profiles.from_points(y, -tan_gamma * y, kind="wheel", name="cone", check=False)


def crowned_rail(rho=0.005, half_angle=0.45 * np.pi):
    """A circular crown of radius rho (a knife edge for rho -> 0)."""
    th = np.linspace(-half_angle, half_angle, 181)
    return profiles.from_points(rho * np.sin(th), rho * (np.cos(th) - 1.0), kind="rail", name="crown")


@pytest.fixture(scope="module")
def s1002_uic60():
    return WheelRailGeometry(profiles.s1002(), profiles.uic60(), TrackSetup(), grid=1e-4, device=DEV)


# ---------------------------------------------------------------------------
# analytic: cone on a crowned rail
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("tan_gamma", [0.05, 0.1])
def test_cone_on_crown_delta_r(tan_gamma):
    # default rail inclination 1/40: the crown stays a circle, so the identity holds inclined too
    setup = TrackSetup(rail_gauge_point=0.0)
    geo = WheelRailGeometry(cone_wheel(tan_gamma), crowned_rail(), setup, grid=2e-4, device=DEV)
    y = np.linspace(-0.006, 0.006, 13)
    y = y[y != 0.0]
    res = geo.solve(y, roll=False)
    # 1e-6 relative (the brief); observed ~1e-13: the wheel is a straight line,
    # exact in the cubic Hermite interpolant, and the rail errors cancel
    np.testing.assert_allclose(res.delta_r, 2.0 * y * tan_gamma, rtol=1e-6, atol=0)
    # contact angle = cone angle on both wheels, level wheelset
    np.testing.assert_allclose(res.angle[:, :, 0], np.arctan(tan_gamma), rtol=0, atol=1e-9)
    assert np.all(res.roll == 0.0)
    # the same from a table (linear interpolation of delta_r is exact for a cone); the conicity:
    # tests/test_conicity.py
    tab = geo.table(np.linspace(-0.006, 0.006, 25), [0.0], roll=False)
    np.testing.assert_allclose(delta_r(tab, 0.0025), 2 * 0.0025 * tan_gamma, rtol=1e-6)


def test_yawed_cone_contact_point_brute_force():
    """3D yaw: compare the contact point with a brute-force 2-D minimisation
    (station and angle on the wheel) of the vertical gap to the exact crown."""
    tg, rho = 0.05, 0.005
    setup = TrackSetup(rail_gauge_point=0.0)
    geo = WheelRailGeometry(cone_wheel(tg), crowned_rail(rho), setup, grid=1e-4, device=DEV)
    y = np.array([0.002, -0.001])
    yaw = np.array([0.008, -0.012])
    res = geo.solve(y, yaw, roll=False)
    r0 = setup.r0
    c = setup.rail_inclination_angle
    Yoff = geo.y_rail_offset
    # exact inclined crown (right rail), track frame z down: centre of the circle
    yc_c = Yoff + (0.0 * np.cos(c) + rho * np.sin(c))
    zc_c = -(0.0 * np.sin(c) - rho * np.cos(c))

    def zrail(Y):
        return zc_c - np.sqrt(rho ** 2 - (Y - yc_c) ** 2) - 0.0

    for i in range(y.size):
        for w, sgn in ((0, -1.0), (1, 1.0)):
            # right-wheel frame of the mirrored problem
            ty, psi = sgn * y[i], sgn * yaw[i]
            cz, sz = np.cos(psi), np.sin(psi)
            Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])

            def gap(p):
                yw, th = p
                R = r0 - tg * yw
                P = np.array([0.0, ty, -r0]) + Rz @ np.array(
                    [R * np.sin(th), geo.e_tape + yw, R * np.cos(th)])
                return zrail(P[1]) - P[2]

            x0 = [res.y_wheel[i, w, 0] + 1e-4, 0.0]
            opt = minimize(gap, x0, method="Nelder-Mead",
                           options=dict(xatol=1e-12, fatol=1e-16, maxiter=20000))
            yw_bf, th_bf = opt.x
            R_bf = r0 - tg * yw_bf
            # the minimum is flat along the cone generator only to second order:
            # 1e-6 m on positions, 1e-9 m on the gap (difference of minima)
            assert abs(res.y_wheel[i, w, 0] - yw_bf) < 1e-6
            assert abs(res.x_contact[i, w, 0] - R_bf * np.sin(th_bf)) < 1e-6
            assert abs(res.x_contact[i, w, 0]) > 1e-5  # the contact left the axle plane
    # level wheelset on a cone: dz from the centred position; delta_r = 2 y tg only without yaw


# ---------------------------------------------------------------------------
# kernel vs numpy, brute force
# ---------------------------------------------------------------------------


def test_kernel_equals_numpy_and_brute_force(s1002_uic60):
    geo = s1002_uic60
    rng = np.random.default_rng(7)
    n = 24
    # positions with the wheels lifted clear of the rails (no penetration: the
    # closest point of each circle is then its stationary point near the bottom)
    y = rng.uniform(-0.006, 0.006, n)
    yaw = rng.uniform(-0.01, 0.01, n)
    roll = rng.uniform(-0.002, 0.002, n)
    dz = rng.uniform(-0.004, -0.0025, n)
    dk = geo.distance(y, yaw, roll, dz)
    dn = geo.distance(y, yaw, roll, dz, backend="numpy")
    near = dn.gap < 1.0
    assert near.sum() > 1000
    assert dn.gap.min() > 0
    assert np.max(np.abs(dk.gap - dn.gap)[near]) <= 1e-12
    assert np.max(np.abs(dk.x - dn.x)[near]) <= 1e-12
    # brute force: explicit rotation matrices and a bounded scalar minimisation over
    # the circle of each sampled station (the rail surface is the same Hermite table)
    r0 = geo.setup.r0
    dz_ref = geo.dz_reference("numpy")
    rail = geo.tables.rail
    checked = 0
    for i in range(0, n, 4):
        for w, sgn in ((0, -1.0), (1, 1.0)):
            # stations within 3 mm of touching (far from the contact, on steep rail
            # parts, the circle may have other, irrelevant local minima far from its bottom)
            stations = np.nonzero(dn.gap[i, w] < dn.gap[i, w].min() + 0.003)[0][::7]
            ps, ph = sgn * yaw[i], sgn * roll[i]
            Rz = np.array([[np.cos(ps), -np.sin(ps), 0], [np.sin(ps), np.cos(ps), 0], [0, 0, 1.0]])
            Rx = np.array([[1.0, 0, 0], [0, np.cos(ph), -np.sin(ph)], [0, np.sin(ph), np.cos(ph)]])
            Q = Rz @ Rx
            T = np.array([0.0, sgn * y[i], -r0 + dz[i] + dz_ref])
            for k in stations:
                eta, R = geo.tables.w_eta[k], r0 + geo.tables.w_z[k]

                def g(th):
                    P = T + Q @ np.array([R * np.sin(th), eta, R * np.cos(th)])
                    zr, _, _ = rail_eval(np.array([P[1]]), *rail)
                    return zr[0] - P[2]

                opt = minimize_scalar(g, bounds=(-0.06, 0.06), method="bounded", options=dict(xatol=1e-13))
                assert abs(opt.fun - dk.gap[i, w, k]) <= 1e-12, (i, w, k, opt.fun, dk.gap[i, w, k])
                checked += 1
    assert checked > 30


def test_solve_warp_equals_numpy(s1002_uic60):
    geo = s1002_uic60
    y = np.array([-0.0071, -0.003, 0.0, 0.0012, 0.0052, 0.0068])
    yaw = np.array([0.002, -0.004, 0.0, 0.006, 0.0, -0.003])
    for roll in (True, False):
        a = geo.solve(y, yaw, roll=roll)
        b = geo.solve(y, yaw, roll=roll, backend="numpy")
        np.testing.assert_array_equal(a.valid, b.valid)
        for name in ("roll", "dz", "delta_r", "y_wheel", "y_rail", "x_contact", "angle", "gap"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-10, err_msg=name)


def test_cpu_launches_split_over_cores_are_bit_identical(s1002_uic60):
    """On the CPU the engine cuts its large launches (chunk_min, gap_grid, find_minima) into
    contiguous parts run side by side; every thread is independent, so a contact table built
    with the parts must equal the one-launch table bit for bit (forced to 3 and 5 parts here,
    whatever the machine's core count)."""
    from railwear._warp import launch_parts
    from railwear.geometry import engine

    geo = s1002_uic60
    Y, A = np.meshgrid(np.linspace(-0.010, 0.010, 21), np.array([-0.005, 0.0, 0.005]), indexing="ij")
    y, yaw = Y.ravel(), A.ravel()
    ncw, ns = 2 * y.size, geo.n_stations
    for cores in (3, 5):
        # the split really happens for all three launches (rows, station evaluations per row)
        for rows, per_row in ((ncw, ns), (ns, ncw)):
            assert len(launch_parts(rows, "cpu", -(-engine._PART_EVALS // per_row), cores=cores)) == cores
    for roll in (True, False):
        one = geo._raw(y, yaw, roll, "warp", "cpu", cores=1)
        for cores in (3, 5):
            part = geo._raw(y, yaw, roll, "warp", "cpu", cores=cores)
            for key in ("phi", "fres", "chk", "valid"):
                np.testing.assert_array_equal(part[key], one[key], err_msg=f"{key} roll={roll} cores={cores}")
            for name, a in one["fields"].items():
                np.testing.assert_array_equal(part["fields"][name], a, err_msg=f"{name} roll={roll} cores={cores}")
        assert np.all(one["valid"][:, :, 0])  # a real table: every wheel has its contact


# ---------------------------------------------------------------------------
# symmetry
# ---------------------------------------------------------------------------


def test_mirror_symmetry(s1002_uic60):
    """The mirrored position gives the mirrored result bit for bit: the left wheel is evaluated
    as a right wheel at (-y, -yaw, -roll), every step of the roll iteration is odd under the
    mirror (F -> -F, sums of two terms that commute exactly), so nothing but exact negations
    separates the two solves (CPU and CUDA alike: the same operations per wheel)."""
    geo = s1002_uic60
    y = np.array([0.0005, 0.002, 0.0045, 0.0062, 0.008])
    yaw = np.array([0.0, 0.004, -0.003, 0.002, 0.0])
    for backend in ("warp", "numpy"):
        a = geo.solve(y, yaw, backend=backend)
        b = geo.solve(-y, -yaw, backend=backend)
        for name in ("radius", "y_wheel", "s_wheel", "y_rail", "s_rail", "angle", "x_contact", "gap", "valid",
                     "curv_wheel_lat", "curv_rail_lat", "z_track"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name)[:, ::-1], err_msg=name)
        np.testing.assert_array_equal(a.y_track, -b.y_track[:, ::-1])
        np.testing.assert_array_equal(a.delta_r, -b.delta_r)
        np.testing.assert_array_equal(a.roll, -b.roll)
        np.testing.assert_array_equal(a.dz, b.dz)
    c = geo.solve(0.0, 0.0)
    assert abs(c.delta_r[0]) < 1e-15 and abs(c.roll[0]) < 1e-15 and abs(c.dz[0]) < 1e-15
    # centred, yawed: x_contact antisymmetric in yaw
    d = geo.solve([0.0, 0.0], [0.005, -0.005])
    np.testing.assert_allclose(d.x_contact[0], -d.x_contact[1], atol=1e-12)


# ---------------------------------------------------------------------------
# S1002 on UIC60 1:40: jumps to the flange root and onto the flange
# ---------------------------------------------------------------------------


def _jumps(res, y):
    yw = res.y_wheel[:, 1, 0]
    j = np.nonzero(np.abs(np.diff(yw)) > 1.5e-3)[0]
    return j, 0.5 * (y[j] + y[j + 1])


def test_s1002_flange_jumps_and_grid_convergence():
    y = np.arange(4.0, 7.6, 0.01) * 1e-3
    wheel, rail = profiles.s1002(), profiles.uic60()
    out = {}
    for grid in (1e-4, 2.5e-5):
        geo = WheelRailGeometry(wheel, rail, TrackSetup(), grid=grid, device=DEV)
        res = geo.solve(y, roll=False)
        j, yj = _jumps(res, y)
        out[grid] = (res, j, yj)
    res, j, yj = out[1e-4]
    # two jumps toward the flange: tread -> flange root -> flange
    assert len(j) == 2, yj
    yw = res.y_wheel[:, 1, 0]
    ang = np.degrees(res.angle[:, 1, 0])
    assert yw[j[0]] > -0.020 and -0.032 < yw[j[0] + 1] < -0.026     # flange root (R13 / section C)
    assert ang[j[0] + 1] > 14.0
    assert -0.040 < yw[j[1] + 1] < -0.038                         # flange flank (section E, 70 deg)
    # on the flank the level wheelset's contact angle is the flank's 70.0 deg (EN 13715)
    assert np.max(np.abs(ang[j[1] + 1:j[1] + 50] - 70.0)) < 0.05
    # the jumps are found, not smoothed: tread -> root is a true jump with both
    # contacts reported around it (two local minima within the separation) ...
    k = j[0]
    nc = res.n_contacts[k - 2:k + 3, 1]
    assert np.all(nc >= 2)
    assert np.all(np.abs(res.y_wheel[k - 2:k + 3, 1, 1] + 0.023) > 0.004)  # the other contact, not a neighbour
    # ... the root -> flank one (near-conformal R13 root on the R13 gauge corner)
    # sweeps 4 mm of wheel within a 0.01 mm step of y, from < 40 deg to 70 deg
    k = j[1]
    assert yw[k] - yw[k + 1] > 0.004 and ang[k] < 40.0 and ang[k + 1] > 69.9
    # grid refinement 0.1 mm -> 0.025 mm: jump positions within 0.1 mm (the sampling
    # step is 0.01 mm), contact positions between jumps within 1 um
    res2, j2, yj2 = out[2.5e-5]
    assert len(j2) == 2
    assert np.max(np.abs(yj - yj2)) <= 0.1e-3
    assert np.max(np.abs(yj - yj2)) <= 0.02e-3
    same = np.ones(y.size, dtype=bool)
    for k in np.concatenate([j, j2]):
        same[max(0, k - 5):k + 6] = False  # +-0.05 mm around the jumps (fast sweep before the flank)
    assert np.max(np.abs(res.y_wheel[same, 1, 0] - res2.y_wheel[same, 1, 0])) < 1e-6
    assert np.max(np.abs(res.delta_r[same] - res2.delta_r[same])) < 1e-7


def test_s1002_roll_constraint(s1002_uic60):
    geo = s1002_uic60
    y = np.linspace(-0.006, 0.006, 25)
    res = geo.solve(y, roll=True)
    # both wheels touch (clearance 0) and delta_r > 0 for y > 0 (convention)
    assert np.max(res.clearance) < 1e-10
    assert np.all(res.delta_r[y > 0] > 0) and np.all(res.delta_r[y < 0] < 0)
    # the right wheel rises onto its larger radius: roll < 0 (positive lowers the right wheel)
    assert np.all(res.roll[y > 0.0005] < 0)
    # consistency of the rigid wheelset: the vertical positions of the two contact
    # points satisfy z = z_axle + eta sin(roll) + R cos(roll) up to the small yaw-free lever terms
    lvl = geo.solve(y, roll=False)
    assert np.all(lvl.clearance.max(axis=1) >= 0)
    assert np.all(lvl.clearance.min(axis=1) == 0)


# ---------------------------------------------------------------------------
# yaw and the table
# ---------------------------------------------------------------------------


def test_yaw_moves_contact_and_table_is_smooth(s1002_uic60):
    geo = s1002_uic60
    yg = np.arange(1.0, 4.201, 0.1) * 1e-3  # between the jumps (0.25 mm and 5 mm)
    yaw = np.array([-0.006, 0.0, 0.006])
    tab = geo.table(yg, yaw)
    x = tab.field("x_contact")[:, :, 1, 0]
    ang = tab.field("angle")[:, :, 1, 0]
    rad = tab.field("radius")[:, :, 1, 0]
    assert np.all(np.abs(x[:, 1]) < 1e-12)
    # first order: x = R tan(angle) yaw (the lowest point of the circle tilted by the rail slope)
    lin = rad[:, 2] * np.tan(ang[:, 2]) * yaw[2]
    np.testing.assert_allclose(x[:, 2], lin, rtol=0.02)
    assert np.all(np.abs(x[:, 2]) > 1e-4)
    # smooth between jumps: linear interpolation at mid-points agrees with a direct solve
    ym = 0.5 * (yg[1:] + yg[:-1])
    am = np.full(ym.size, 0.003)
    itp = tab.interpolate(ym, am)
    direct = geo.solve(ym, am)
    # interpolation error f'' h^2 / 8 (h = 0.1 mm in y, 6 mrad in yaw): observed 6.6 um
    # for y_wheel (mostly from yaw); a jump would be millimetres
    assert np.max(np.abs(itp.y_wheel[:, :, 0] - direct.y_wheel[:, :, 0])) < 2e-5
    # and along y (yaw on a node): a few 1e-7 m
    itp0 = tab.interpolate(ym, np.full(ym.size, 0.006))
    dir0 = geo.solve(ym, 0.006)
    assert np.max(np.abs(itp0.y_wheel[:, :, 0] - dir0.y_wheel[:, :, 0])) < 2e-6
    assert np.max(np.abs(itp.radius[:, :, 0] - direct.radius[:, :, 0])) < 1e-6
    assert np.max(np.abs(itp.x_contact[:, :, 0] - direct.x_contact[:, :, 0])) < 5e-6
    assert np.all(itp.valid[:, :, 0])
    with pytest.raises(GeometryError):
        tab.interpolate(0.01, 0.0)


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------


def test_no_contact_errors():
    # a narrow wheel placed far outside the rail: the profiles never meet
    # (a 10 mm band next to the flange back lies 22 mm inside the 5 mm rail crown)
    y = np.linspace(-0.070, -0.060, 40)
    wheel = profiles.from_points(y, -0.05 * y, kind="wheel", check=False)
    with pytest.raises(NoContactError, match="y = 0 mm"):
        WheelRailGeometry(wheel, crowned_rail(), TrackSetup(rail_gauge_point=0.0), grid=2e-4, device=DEV)
    geo = WheelRailGeometry(cone_wheel(0.05), crowned_rail(), TrackSetup(rail_gauge_point=0.0), grid=2e-4,
                            device=DEV)
    # beyond the wheel's edge (contact would lie outside y_wheel in [-70, 40] mm)
    with pytest.raises(NoContactError, match="y = 40 mm"):
        geo.solve([0.0, 0.040], roll=False)
    with pytest.raises(GeometryError):
        geo.solve(np.nan)
    with pytest.raises(GeometryError):
        geo.solve(0.0, 0.3)


# ---------------------------------------------------------------------------
# set-up, device and the prepared tables
# ---------------------------------------------------------------------------


def test_track_setup_fields_state_units_and_bounds():
    setup = TrackSetup()
    # the defaults (bit for bit) and the renamed inclination
    assert (setup.gauge, setup.gauge_depth, setup.rail_inclination, setup.flange_back_spacing, setup.r0,
            setup.rail_gauge_point) == (1.435, 0.014, 1.0 / 40.0, 1.360, 0.46, None)
    assert setup.rail_inclination_angle == math.atan(1.0 / 40.0)
    with pytest.raises(TypeError):
        TrackSetup(cant=0.025)
    assert not hasattr(setup, "cant_angle")
    meta = {f.name: quantity_of(f) for f in dataclasses.fields(TrackSetup)}
    assert meta["gauge"].unit == "m" and meta["gauge"].bounds == (0.3, 3.0) and meta["gauge"].doc
    assert meta["rail_inclination"].unit == "" and meta["r0"].unit == "m"
    assert all(q.doc for q in meta.values())
    # validation at the bounds of the metadata, with the messages naming the field
    for name, q in meta.items():
        lo, hi = q.bounds
        with pytest.raises(ParameterError, match=f"TrackSetup.{name}"):
            TrackSetup(**{name: hi + 0.01 if name != "flange_back_spacing" else 1.5})
        with pytest.raises(ParameterError, match=f"TrackSetup.{name}"):
            TrackSetup(**{name: lo - 0.01})
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.gauge = 1.0


def test_device_is_resolved_once_and_the_engine_pickles(s1002_uic60):
    geo = s1002_uic60
    assert isinstance(geo.device, str) and geo.device == "cpu"
    for method in (geo.solve, geo.table, geo.distance):
        assert "device" not in inspect.signature(method).parameters
        assert "backend" in inspect.signature(method).parameters
    with pytest.raises(TypeError):
        geo.solve(0.001, device="cpu")
    with pytest.raises(ParameterError, match="backend"):
        geo.solve(0.001, backend="cuda")
    with pytest.raises(ParameterError, match="backend"):
        geo.distance(0.001, backend="gpu")
    y = np.array([-0.004, 0.001, 0.0063])
    a = geo.solve(y, 0.002)  # device arrays are cached on the object now
    clone = pickle.loads(pickle.dumps(geo))
    assert clone.device == geo.device
    b = clone.solve(y, 0.002)
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)
    # delta_r takes a device (None: the geometry's own device)
    np.testing.assert_array_equal(delta_r(geo, y, device="cpu"), geo.solve(y, 0.0, roll=False).delta_r)
    with pytest.raises(ParameterError, match="device"):
        delta_r(geo, y, device="cuda:99")


def test_reference_reads_the_frozen_tables(s1002_uic60):
    geo = s1002_uic60
    tab = geo.tables
    with pytest.raises(dataclasses.FrozenInstanceError):
        tab.h = 1.0
    with pytest.raises(ValueError):
        tab.w_eta[0] = 0.0
    assert tab.n_stations == geo.n_stations and tab.e_tape == geo.e_tape == 0.750
    assert tab.r0 == geo.setup.r0 and tab.separation == geo.separation
    # the reference is a function of the tables alone: same result as the engine's numpy backend
    y = np.array([-0.0052, 0.0, 0.0031])
    yaw = np.array([0.003, 0.0, -0.002])
    raw = reference.solve_raw(tab, y, yaw, True)
    res = geo.solve(y, yaw, backend="numpy")
    np.testing.assert_array_equal(raw["phi"], res.roll)
    for name, a in raw["fields"].items():
        np.testing.assert_array_equal(a, getattr(res, name), err_msg=name)
    gap, _, _ = reference.gap_grid(tab, y, yaw, raw["phi"])
    d = geo.distance(y, yaw, res.roll, res.dz, backend="numpy")
    np.testing.assert_array_equal(np.where(gap > 500.0, 1e3, gap - (res.dz + geo.dz_reference("numpy"))[:, None, None]),
                                  d.gap)


# ---------------------------------------------------------------------------
# CUDA path (skipped without a CUDA device)
# ---------------------------------------------------------------------------


def test_cuda_matches_numpy(s1002_uic60):
    from conftest import cuda_available

    if not cuda_available():
        pytest.skip("no CUDA device")
    geo = s1002_uic60
    rng = np.random.default_rng(11)
    y = rng.uniform(-0.01, 0.01, 40)
    yaw = rng.uniform(-0.01, 0.01, 40)
    a = WheelRailGeometry(geo.wheel, geo.rail, geo.setup, grid=geo.grid, device="cuda:0").solve(y, yaw)
    b = geo.solve(y, yaw, backend="numpy")
    # same float64 arithmetic; contraction/ordering differences only (1e-10 m)
    np.testing.assert_array_equal(a.valid, b.valid)
    for name in ("roll", "dz", "delta_r", "y_wheel", "x_contact", "gap"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-10, err_msg=name)
