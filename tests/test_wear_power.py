"""Frictional power density: energy consistency with the rigid-slip power,
strip integrals, and the conserving mapping onto the wheel profile."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import device_params
from railwear.contact import fastsim, fastsim_forces, hertz_patch
from railwear.errors import ParameterError
from railwear.wear import (accumulate_on_profile, accumulate_solution, patch_power, power_density,
                           profile_bins, strip_power)

MU, V = 0.3, 20.0
A, B, N = 6e-3, 4e-3, 1e5
# creepages with a substantial slip zone (u = F_lin/(mu N) between ~0.5 and ~2)
NO_SPIN = np.array([[1e-3, 0, 0], [0, 1e-3, 0], [6e-4, -8e-4, 0], [2e-3, 1e-3, 0]])
SPIN = np.array([[1e-3, 0, 0.5], [0, -5e-4, 1.0], [2e-4, 2e-4, 0.3]])


def _errors(cases, grids, conjugate):
    out = []
    for m in grids:
        patch = hertz_patch(A, B, np.full(len(cases), N), nx=m, ny=m)
        s = fastsim(patch, cases, mu=MU, V=V, device="cpu")
        mz = s.info["Mz_conjugate"] if conjugate else s.Mz
        rigid = -V * (cases[:, 0] * s.Fx + cases[:, 1] * s.Fy + cases[:, 2] * mz)
        out.append(np.abs(patch_power(s) / rigid - 1))
    return np.array(out)


def test_energy_consistency_without_spin():
    # patch integral of the power density = -V (xi Fx + eta Fy) up to the discretisation
    # error, which shrinks about 4x per grid doubling (measured: 3-12%, 0.7-2.9%, 0.2-0.9% at
    # 20, 40, 80 cells per axis: the trailing-edge unloading resolved by a few cells).
    e = _errors(NO_SPIN, (20, 40, 80), conjugate=False)
    assert np.all(e[1] < e[0]) and np.all(e[2] < e[1])
    assert e[1].max() < 0.04 and e[2].max() < 0.015
    assert np.all(e[0] / e[2] > 5)


def test_energy_consistency_with_spin():
    # with spin, FASTSIM's slip is (xi - (L1/L3) phi y, eta + (L2/L3) phi x): its rigid-slip power
    # uses Mz* = sum((L2/L3) x qy - (L1/L3) y qx) dA (info['Mz_conjugate']); same convergence
    # (measured 5-17%, 1.4-4.1%, 0.4-1.4% at 20, 40, 80)
    e = _errors(SPIN, (20, 40, 80), conjugate=True)
    assert np.all(e[1] < e[0]) and np.all(e[2] < e[1])
    assert e[1].max() < 0.05 and e[2].max() < 0.015
    # with the true moment the difference phi (Mz - Mz*) stays (three-flexibility theory,
    # not discretisation): it does not shrink with the grid
    e_true = _errors(SPIN[:1], (40, 80), conjugate=False)
    assert e_true[1, 0] > 0.02


def _random_solutions(rng, n, nx, ny):
    """n random Hertz patches (semi-axes 3-8 mm, 20-100 kN) and creepages, solved by FASTSIM."""
    patch = hertz_patch(rng.uniform(3e-3, 8e-3, n), rng.uniform(3e-3, 8e-3, n), rng.uniform(2e4, 1e5, n),
                        nx=nx, ny=ny)
    cr = np.stack([rng.normal(0, 1e-3, n), rng.normal(0, 1e-3, n), rng.normal(0, 0.5, n)], 1)
    return patch, cr, fastsim(patch, cr, mu=MU, V=V, device="cpu")


def test_strip_power_integrates_to_patch_power():
    n = 30
    patch, cr, s = _random_solutions(np.random.default_rng(5), n, nx=30, ny=26)
    y, P = strip_power(s)
    assert P.shape == (n, 26) and np.all(P >= 0) and np.all(power_density(s) >= 0)
    np.testing.assert_allclose((P * patch.dy[:, None]).sum(1), patch_power(s), rtol=1e-12)
    f = fastsim_forces(patch, cr, mu=MU, V=V, device="cpu")
    y2, P2 = strip_power(f)
    np.testing.assert_allclose(P2, P, rtol=1e-12, atol=1e-12 * P.max())
    np.testing.assert_allclose(f.power, patch_power(s), rtol=1e-12)


@pytest.mark.parametrize("device", device_params())
def test_accumulate_on_profile_conserves_and_locates(device):
    rng = np.random.default_rng(2)
    n = 400
    patch, _, s = _random_solutions(rng, n, nx=20, ny=16)
    y, P = strip_power(s)
    s_c = rng.uniform(-0.04, 0.04, n)
    w = rng.uniform(0.1, 1.0, n)
    s_grid = np.sort(np.concatenate([np.linspace(-0.06, 0.06, 300), rng.uniform(-0.06, 0.06, 50)]))
    edges, widths = profile_bins(s_grid)
    dens = accumulate_on_profile(y, P, s_c, 0.03, s_grid, weights=w, device=device)
    total = (w[:, None] * P * patch.dy[:, None]).sum()
    assert (dens * widths).sum() == pytest.approx(total, rel=1e-12)
    # same through the power-density field (strip integral inside the kernel)
    dens2 = accumulate_solution(s, s_c, 0.03, s_grid, weights=w, device=device)
    np.testing.assert_allclose(dens2, dens, rtol=1e-10, atol=1e-12 * dens.max())
    # rows: wheel 0 / wheel 1 split sums back to the total
    rows = (np.arange(n) % 2).astype(int)
    d2 = accumulate_on_profile(y, P, s_c, 0.03, s_grid, weights=w, rows=rows, n_rows=2, device=device)
    np.testing.assert_allclose(d2.sum(0), dens, rtol=1e-10, atol=1e-12 * dens.max())
    # one patch on a fine grid: the density is P(y) at s = s_contact + y
    fine = np.linspace(-0.02, 0.02, 4001)   # 10 um bins, strips are 0.4-1 mm wide
    k = int(np.argmax(P.sum(1)))
    d1 = accumulate_on_profile(y[k:k + 1], P[k:k + 1], 0.005, 0.0, fine, device=device)
    j = P.shape[1] // 2
    np.testing.assert_allclose(np.interp(0.005 + y[k, j], fine, d1), P[k, j], rtol=1e-9)
    assert d1[np.abs(fine - 0.005) > patch.b[k] + 2e-5].max() == 0.0


def test_accumulate_edges_and_options():
    y = np.array([[-1e-3, 0.0, 1e-3]])
    P = np.array([[1.0, 2.0, 3.0]])
    s_grid = np.linspace(0.0, 0.01, 11)
    _, widths = profile_bins(s_grid)
    # contact point beyond the grid end: power lands in the end bin, integral conserved
    d = accumulate_on_profile(y, P, 0.0105, 0.0, s_grid, device="cpu")
    assert (d * widths).sum() == pytest.approx(6e-3, rel=1e-12) and d[-1] > 0 and d[:-2].sum() == 0
    # patch y measured horizontally: s = s_c + y / cos(angle) stretches the strips (x2 at
    # 60 deg) while the power is conserved
    fine = np.linspace(0.0, 0.01, 2001)
    _, wf = profile_bins(fine)
    dt = accumulate_on_profile(y, P, 0.005, np.radians(60), fine, device="cpu")
    dh = accumulate_on_profile(y, P, 0.005, np.radians(60), fine, along="horizontal", device="cpu")
    assert (dh * wf).sum() == pytest.approx(6e-3, rel=1e-12)
    assert (dh > 0).sum() == pytest.approx(2 * (dt > 0).sum(), abs=2)
    with pytest.raises(ParameterError):
        accumulate_on_profile(y, P, 0.005, 0.0, s_grid[::-1], device="cpu")
    with pytest.raises(ParameterError):
        accumulate_on_profile(y, P[:, :2], 0.005, 0.0, s_grid, device="cpu")


def test_fastsim_patches_equal_hertz_patch():
    # the wear power's patch builder (one unit template scaled) gives hertz_patch's grid,
    # pressure and cells inside to round-off, and the same FASTSIM strip power
    from railwear.wear.sampling import _fastsim_patches

    rng = np.random.default_rng(4)
    n = 50
    a, b, Nn = rng.uniform(3e-3, 8e-3, n), rng.uniform(3e-3, 8e-3, n), rng.uniform(2e4, 1e5, n)
    ref = hertz_patch(a, b, Nn, nx=16, ny=12)
    got = _fastsim_patches(a, b, Nn, 16, 12)
    for f in ("x", "y", "dx", "dy", "pressure"):
        np.testing.assert_allclose(getattr(got, f), getattr(ref, f), rtol=1e-13, atol=1e-13 * np.abs(getattr(ref, f)).max())
    np.testing.assert_array_equal(got.inside, ref.inside)
    cr = np.stack([rng.normal(0, 1e-3, n), rng.normal(0, 1e-3, n), rng.normal(0, 0.5, n)], 1)
    _, P_ref = strip_power(fastsim_forces(ref, cr, mu=MU, V=V, device="cpu"))
    _, P_got = strip_power(fastsim_forces(got, cr, mu=MU, V=V, device="cpu"))
    np.testing.assert_allclose(P_got, P_ref, rtol=1e-10, atol=1e-12 * P_ref.max())


def _overlap_reference(lo, hi, total, rows, n_rows, edges):
    """Bin amounts by brute force: every interval's overlap with every bin (the end bins
    reaching out past the grid ends), in numpy, for the kernels' ramp-and-ends binning."""
    e0 = np.repeat(edges[:-1][None, :], lo.size, 0)
    e1 = np.repeat(edges[1:][None, :], lo.size, 0)
    e0[:, 0] = np.minimum(e0[:, 0], lo)
    e1[:, -1] = np.maximum(e1[:, -1], hi)
    ov = np.clip(np.minimum(hi[:, None], e1) - np.maximum(lo[:, None], e0), 0.0, None)
    out = np.zeros((n_rows, edges.size - 1))
    np.add.at(out, rows, total[:, None] * ov / (hi - lo)[:, None])
    return out


def test_binning_is_the_exact_overlap_on_a_fine_irregular_grid():
    # strips 0.2-2 mm wide on an irregular grid of 8-30 um bins (each strip covers 7-250
    # bins), some past either end of the grid, in several rows: the kernel's density times
    # the bin widths equals the brute-force overlaps to round-off (1e-13 of the largest bin),
    # bins no strip covers are exactly zero, and rows in any order give the same
    rng = np.random.default_rng(11)
    s_grid = np.cumsum(rng.uniform(8e-6, 30e-6, 5000))
    n, ny = 40, 6
    half_w = rng.uniform(0.6e-3, 6e-3, n)
    y = np.linspace(-1.0, 1.0, ny)[None, :] * half_w[:, None] * (1 - 1 / ny)
    P = rng.uniform(0.0, 50.0, (n, ny))
    P[:5] = 0.0                                            # patches without power add nothing
    s_c = rng.uniform(s_grid[0] - 4e-3, s_grid[-1] + 4e-3, n)
    rows = rng.integers(0, 3, n)
    edges, widths = profile_bins(s_grid)
    d = accumulate_on_profile(y, P, s_c, 0.0, s_grid, rows=rows, n_rows=3, device="cpu")
    dy = y[:, 1] - y[:, 0]
    lo = (s_c[:, None] + y - dy[:, None] / 2).ravel()
    ref = _overlap_reference(lo, lo + np.repeat(dy, ny), (P * dy[:, None]).ravel(), np.repeat(rows, ny), 3,
                             edges)
    amount = d * widths
    np.testing.assert_allclose(amount, ref, rtol=0, atol=1e-13 * ref.max())
    assert np.all(amount[ref == 0.0] == 0.0) and (ref == 0.0).sum() > 100
    back = accumulate_on_profile(y[::-1], P[::-1], s_c[::-1], 0.0, s_grid, rows=rows[::-1], n_rows=3,
                                 device="cpu")
    np.testing.assert_allclose(back, d, rtol=1e-13, atol=1e-13 * d.max())


def test_fused_kernel_four_strips_per_thread_is_bit_identical():
    # the CPU default (four strips marched in lock step per thread) and one strip per thread give
    # the same bits on the CPU, also where ny is no multiple of four, with a wear law, mirrored
    # patches and rows in no order
    from railwear.wear import make_law
    from railwear.wear.power import fastsim_on_profile

    rng = np.random.default_rng(12)
    n = 300
    args = (rng.uniform(2e-3, 8e-3, n), rng.uniform(2e-3, 8e-3, n), rng.uniform(2e4, 1e5, n),
            np.stack([rng.normal(0, 2e-3, n), rng.normal(0, 2e-3, n), rng.normal(0, 1.0, n)], 1),
            rng.uniform(-0.02, 0.02, n), np.linspace(-0.03, 0.03, 3001))
    for ny in (8, 11):
        kw = dict(mu=0.3, V=40.0, nx=10, ny=ny, law=make_law("archard_kth"), mirror=rng.random(n) < 0.5,
                  rows=rng.integers(0, 4, n), n_rows=4, device="cpu")
        one = fastsim_on_profile(*args, kernel="strips", **kw)
        four = fastsim_on_profile(*args, kernel="strips4", **kw)
        assert one.shape == (2, 4, 3001) and one[0].max() > 0 and one[1].max() > 0
        np.testing.assert_array_equal(four, one)
    with pytest.raises(ParameterError, match="kernel"):
        fastsim_on_profile(*args, kernel="patches", **kw)


# ---------------------------------------------------------------------------
# Sampling in time (railwear.wear.sampling.sample_times)
# ---------------------------------------------------------------------------

def test_sample_times_put_one_sample_in_each_interval_and_continue_over_chunks(monkeypatch):
    import railwear.wear.sampling as smp

    t, k = smp.sample_times(0.5, 1e-3)
    assert t.size == 501 and k == 500 and t[0] == 0.0 and t[-1] == 0.5
    i = np.arange(1, 500)
    assert np.all(t[1:-1] > (i - 1) * 1e-3) and np.all(t[1:-1] < i * 1e-3)   # interval i holds sample i
    t2, k2 = smp.sample_times(0.5, 1e-3, k)                                  # the next chunk goes on
    assert k2 == 1000 and not np.allclose(t2[1:-1], t[1:-1])
    np.testing.assert_allclose(t2[1:-1] / 1e-3 - (i - 1), np.mod((500 + i) * smp._WEYL, 1.0), atol=1e-9)
    assert smp.sample_times(0.25, 1e-3, 7)[0].size == 251 and smp.sample_times(1e-4, 1e-3)[0].size == 2
    monkeypatch.setattr(smp, "STRATIFIED", False)
    np.testing.assert_array_equal(smp.sample_times(0.5, 1e-3, 123)[0], np.linspace(0.0, 0.5, 501))


def test_stratified_samples_give_the_time_mean_distribution_of_a_periodic_motion(monkeypatch):
    """The time-mean distribution of a periodic position x = sin(2 pi t / T) is the arcsine law
    (share of time in [a, b]: (asin b - asin a) / pi). Sampled every 1 ms on the 57.01 ms period of
    flange hunting at 153 m/s, whose 57 samples a period nearly repeat their phases, the histogram
    on 400 bins after 2 s lies 0.13 (relative L2) from the law with the stratified samples; an
    independent random sample of the same size (2,000) would lie about 0.31 off, the regular grid
    lies 0.80 off (it needs about 5.5 s, the period of its phases' drift, to settle)."""
    import railwear.wear.sampling as smp

    T, edges = 57.01e-3, np.linspace(-1.0, 1.0, 401)
    law = np.diff(np.arcsin(edges)) / np.pi

    def error_after(t_total):
        k, t0, xs = 0, 0.0, []
        while t0 < t_total - 1e-12:
            t, k = smp.sample_times(0.5, 1e-3, k)
            xs.append(np.sin(2.0 * np.pi * (t0 + t[1:]) / T))
            t0 += 0.5
        x = np.concatenate(xs)
        return np.linalg.norm(np.histogram(x, edges)[0] / x.size - law) / np.linalg.norm(law)

    assert error_after(2.0) < 0.2
    monkeypatch.setattr(smp, "STRATIFIED", False)
    assert error_after(2.0) > 0.5
