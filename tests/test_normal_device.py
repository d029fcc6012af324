"""The device path of the discretised normal problem (``solve_normal(backend="device")``: DC-FFT
products by Warp tile FFTs, the Polonsky-Keer CG steps as kernels) and of the wear loop's
numerical patches (``numerical_patches(backend="device")``), against the numpy path of the
same discretisation and against Hertz's solution. Run on Warp's CPU device here; the
``cuda:0`` cases run where a GPU is present.

Tolerance of the comparisons with the numpy path: both iterations stop at the first
iterate whose relative pressure change ``sum|p_k - p_(k-1)| / sum p_k`` is below ``tol``
(1e-10); they run the same steps in a different summation order (FFT round-off 1e-15,
atomic sums on a GPU), so they may stop one iteration apart, and the two iterates then
differ by about one step, O(tol) relative in the L1 sense, at most a few tens of ``tol``
in the largest cell (the CG's convergence factor per step is 0.5-0.9 here, hence at most
about ten times ``tol`` for the remaining error of each). Asserted: max |dp| <= 1e-8 max p
(100 tol), approach 1e-9 relative, the contact sets equal except in cells whose pressure
is below 1e-8 of the peak, the load exact (1e-12). Measured on the CPU device: at most 8e-11
of the peak (a patch whose two runs stopped one iteration apart), else 1e-14."""

import numpy as np
import pytest

from conftest import device_params
from railwear import ContactError, ConvergenceError, ParameterError
from railwear.contact import hertz, hertz_curvatures, numerical_patches, solve_normal
from railwear.contact.exact import ConvolutionPlan, influence_coefficients
from railwear.contact.exact.normal import DeviceNormalPlan
from test_numerical_normal import NU, R_ROLL, E, G, _arc_profiles

TOL = 1e-10


def _same(s1, s2):
    """The numpy and device NormalSolutions equal to the CG tolerance (module docstring)."""
    pm = s1.pressure.max(axis=(1, 2))[:, None, None]
    assert np.max(np.abs(s1.pressure - s2.pressure) / pm) < 1e-8
    np.testing.assert_allclose(s2.approach, s1.approach, rtol=1e-9, atol=0)
    np.testing.assert_allclose(s2.N, s1.N, rtol=1e-12, atol=0)
    diff = s1.inside != s2.inside
    assert np.all(np.maximum(s1.pressure, s2.pressure)[diff] < 1e-8 * np.broadcast_to(pm, diff.shape)[diff])
    assert np.all(np.abs(s1.iterations - s2.iterations) <= 2)
    assert np.all(s2.residual <= TOL)


@pytest.mark.parametrize("device", device_params())
def test_device_normal_product_equals_the_direct_sum(device):
    """u_n = sum_J Knn(I - J) p_J by the device's tile FFTs equals the direct sum over the
    closed-form coefficients and the host DC-FFT, on three grids of different cell sizes
    (float64 transforms of <= 64 x 64 points: round-off 1e-14 of the largest displacement)."""
    rng = np.random.default_rng(3)
    nx, ny = 9, 13
    dx, dy = np.array([1e-4, 2e-4, 1.5e-4]), np.array([2e-4, 1e-4, 1.2e-4])
    p = rng.random((3, nx, ny)) * 1e9
    u = DeviceNormalPlan(nx, ny, dx, dy, G, NU, device).normal(p)
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    mx = I.ravel()[:, None] - I.ravel()[None, :]
    my = J.ravel()[:, None] - J.ravel()[None, :]
    for k in range(3):
        K = influence_coefficients(mx, my, dx[k], dy[k], G, NU)[0]
        ref = (K @ p[k].ravel()).reshape(nx, ny)
        assert np.max(np.abs(u[k] - ref)) < 1e-13 * np.abs(ref).max()
    host = ConvolutionPlan.build(nx, ny, dx, dy, G, NU, extend_x=False, tangential=False).normal(p)
    assert np.max(np.abs(u - host)) < 1e-13 * np.abs(host).max()


def _hertz_batch():
    """Three Hertzian gaps A x^2 + B y^2 (B/A = 0.5, 1.8, 4) on 24 x 20 cells of different
    sizes around their ellipses, 30-90 kN."""
    N = np.array([30e3, 60e3, 90e3])
    a = np.array([5e-3, 6e-3, 8e-3])
    b = np.array([7e-3, 4.5e-3, 4e-3])
    A, B = hertz_curvatures(a, b, N, G, NU)
    nx, ny = 24, 20
    dx, dy = 2.5 * a / nx, 2.5 * b / ny
    x = (np.arange(nx) - 0.5 * (nx - 1))[None, :] * dx[:, None]
    y = (np.arange(ny) - 0.5 * (ny - 1))[None, :] * dy[:, None]
    h = A[:, None, None] * x[:, :, None] ** 2 + B[:, None, None] * y[:, None, :] ** 2
    return h, dx, dy, N, x, y


@pytest.mark.parametrize("device", device_params())
def test_device_normal_equals_numpy_on_hertzian_gaps(device):
    """Force and approach modes on a batch of three Hertzian gaps: the device path gives the
    numpy path's solution to the CG tolerance (module docstring)."""
    h, dx, dy, N, x, y = _hertz_batch()
    kw = dict(G=G, nu=NU, tol=TOL, x=x, y=y)
    s1 = solve_normal(h, dx, dy, N=N, backend="numpy", **kw)
    s2 = solve_normal(h, dx, dy, N=N, backend="device", device=device, **kw)
    _same(s1, s2)
    d = s1.approach * np.array([0.5, 0.8, 1.0])
    _same(solve_normal(h, dx, dy, approach=d, backend="numpy", **kw),
          solve_normal(h, dx, dy, approach=d, backend="device", device=device, **kw))


def _worn_case():
    """The conformal worn wheel of test_numerical_normal.py (gap below 2 um over +-6 mm)."""
    y1, y2 = 1e-3, 6e-3

    def gap(y):
        return 2.0 * y1 ** 2 * (y / y1) ** 2 / (1.0 + (y / y1) ** 2) + 20.0 * np.maximum(np.abs(y) - y2, 0.0) ** 2

    return _arc_profiles(None, 0.3, wheel_gap=gap), 2.0


@pytest.mark.parametrize("device", device_params())
def test_device_numerical_patches_equal_numpy(device):
    """numerical_patches on the Hertzian arcs (R 1.0 m on 0.3 m) and on the conformal worn
    gap, 20 x 20 cells, 60 kN: the device backend builds the same windows and grids (cell
    centres to 1e-12 relative) and the numpy backend's pressure to the CG tolerance."""
    for (wheel, rail, sw, sr), B in (( _arc_profiles(1.0, 0.3), 0.5 * (1.0 + 1.0 / 0.3)), _worn_case()):
        hz = hertz(1.0 / (2 * R_ROLL), B, 60e3, E=E, nu=NU)
        kw = dict(nx=20, ny=20, G=G, nu=NU, tol=TOL)
        r1 = numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, 60e3, hz.a, hz.b, backend="numpy", **kw)
        r2 = numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, 60e3, hz.a, hz.b, backend="device", device=device,
                               **kw)
        np.testing.assert_array_equal(r1.rounds, r2.rounds)
        for f in ("x", "y", "dx", "dy"):
            a1, a2 = getattr(r1.patch, f), getattr(r2.patch, f)
            np.testing.assert_allclose(a2, a1, rtol=1e-12, atol=1e-12 * np.abs(a1).max())
        _same(r1.normal, r2.normal)
        np.testing.assert_allclose(r2.patch.a, r1.patch.a, rtol=1e-6)
        np.testing.assert_allclose(r2.patch.b, r1.patch.b, rtol=1e-6)


@pytest.mark.parametrize("device", device_params())
def test_device_numerical_patch_reproduces_hertz(device):
    """The Hertzian arcs (B/A = 2.0, 60 kN) on 32 x 32 cells by the device backend: Hertz's
    area within 4 %, peak pressure within 4 %, approach within 2 % (the grid error, as for the
    numpy path in test_numerical_normal.py), the load carried exactly."""
    wheel, rail, sw, sr = _arc_profiles(1.0, 0.3)
    N = 60e3
    hz = hertz(1.0 / (2 * R_ROLL), 0.5 * (1.0 + 1.0 / 0.3), N, E=E, nu=NU)
    res = numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, N, hz.a, hz.b, nx=32, ny=32, G=G, nu=NU,
                            backend="device", device=device)
    sol = res.normal
    assert abs(sol.area[0] / (np.pi * hz.a * hz.b) - 1.0) < 0.04
    assert abs(sol.pressure.max() / hz.p0 - 1.0) < 0.04
    assert abs(sol.approach[0] / hz.approach - 1.0) < 0.02
    assert abs(res.patch.pressure.sum() * res.patch.dx[0] * res.patch.dy[0] / N - 1.0) < 1e-10
    assert np.all(sol.edge_contact == 0)


@pytest.mark.parametrize("device", device_params())
def test_device_profile_gap_equals_numpy(device):
    """profile_gap's polylines, graphs and query on the device equal the numpy ones on the
    S1002 / UIC60 1:40 contact point pairs of lateral shifts -8..8 mm (tread, flange root and
    flange contacts, both wheels) over +-25 mm, where the profiles end or fold back too: the
    same cells are far (1 m), the others agree to 1e-10 m (the numpy query interpolates all
    rows in one call, their abscissae offset by up to 4.4e3 m, whose float64 spacing of 1e-12 m
    times the slopes dn/dt of the curves, up to 10, gives 1e-11 m; the gaps that matter are
    the approaches, 1e-5 m and more)."""
    from railwear.contact import profile_gap
    from railwear.geometry import TrackSetup, WheelRailGeometry
    from railwear.profiles import s1002, uic60

    geo = WheelRailGeometry(s1002(), uic60(), TrackSetup(), grid=2e-4, device="cpu")
    cg = geo.solve(np.linspace(-8e-3, 8e-3, 33), np.zeros(33))
    sw, sr = cg.s_wheel[cg.valid], cg.s_rail[cg.valid]
    t = np.linspace(-0.025, 0.025, 501)
    h1 = profile_gap(geo.wheel, geo.rail, sw, sr, t, backend="numpy")
    h2 = profile_gap(geo.wheel, geo.rail, sw, sr, t, backend="device", device=device)
    far = h1 == 1.0
    assert far.any() and (~far).any()
    np.testing.assert_array_equal(h2 == 1.0, far)
    assert np.max(np.abs(h2 - h1)[~far]) < 1e-10


BAD = [
    ("no load", dict(N=0.0), ContactError),
    ("both modes", dict(N=1e4, approach=1e-5), ParameterError),
    ("neither mode", dict(), ParameterError),
    ("nan gap", dict(N=1e4, h_scale=np.nan), ParameterError),
    ("poisson", dict(N=1e4, nu=0.7), ParameterError),
    ("no contact", dict(approach=-1e-6), ContactError),
    ("cell size", dict(N=1e4, dx=-1e-4), ParameterError),
    ("iterations", dict(N=1e4, max_iter=2), ConvergenceError),
]


@pytest.mark.parametrize("device", device_params())
@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_device_bad_input_raises_as_the_numpy_path(case, device):
    """The same bad input raises the same error type on both backends."""
    _name, kw, err = case
    h, dx, dy, _N, _x, _y = _hertz_batch()
    kw = dict(kw)
    h = h[:1] * kw.pop("h_scale", 1.0)
    kw.setdefault("dx", dx[:1])
    base = dict(dy=dy[:1], G=G, nu=NU)
    base.update(kw)
    for backend in ("numpy", "device"):
        with pytest.raises(err):
            solve_normal(h, backend=backend, device=device, **base)


def test_unknown_backend_or_device_is_a_parameter_error():
    h, dx, dy, N, _x, _y = _hertz_batch()
    with pytest.raises(ParameterError, match="backend"):
        solve_normal(h, dx, dy, N=N, G=G, nu=NU, backend="gpu")
    with pytest.raises(ParameterError, match="device"):
        solve_normal(h, dx, dy, N=N, G=G, nu=NU, backend="device", device="cuda:17")
    wheel, rail, sw, sr = _arc_profiles(1.0, 0.3)
    with pytest.raises(ParameterError, match="backend"):
        numerical_patches(wheel, rail, sw, sr, 0.0, R_ROLL, 6e4, 6e-3, 4e-3, nx=8, ny=8, backend="warp")
