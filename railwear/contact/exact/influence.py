"""Half-space influence coefficients of uniform rectangular elements and their
DC-FFT convolution.

Assumptions (stated once, used by the exact solver):

* two elastic half-spaces with the same shear modulus ``G`` and Poisson ratio
  ``nu`` (quasi-identical bodies: the normal and tangential problems decouple,
  Kalker 1990 ch. 1; Johnson 1985 eq. 3.86);
* piecewise-constant tractions on uniform ``dx x dy`` rectangles; the relative
  surface displacement is evaluated at the element centres (collocation);
* tractions act on body 1, ``u = u(body 1) - u(body 2)`` (twice the
  displacement of one half-space).

For a unit traction on the rectangle ``|xi| <= dx/2, |eta| <= dy/2`` the
displacement at ``(x, y)`` is (``X = x - xi``, ``Y = y - eta``, ``rho = |X|``)::

    u_n = (1-nu)/(pi G) I1,                 I1  = integral of 1/rho
    u_x = [(1-nu) I1 + nu Ixx]/(pi G) px + nu Ixy/(pi G) py
    u_y = nu Ixy/(pi G) px + [(1-nu) I1 + nu Iyy]/(pi G) py

with ``Ixx``, ``Iyy``, ``Ixy`` the integrals of ``X^2/rho^3``, ``Y^2/rho^3``,
``XY/rho^3`` over the element (Love 1929, Phil. Trans. A 228:377; Kalker 1990
ch. 5). Their closed forms follow from the primitives (``d^2F/dXdY`` = the
integrand)::

    1/rho   : X asinh(Y/|X|) + Y asinh(X/|Y|)
    X^2/rho^3: Y asinh(X/|Y|)        Y^2/rho^3: X asinh(Y/|X|)
    XY/rho^3 : -rho

evaluated at the four corners with alternating signs.

The convolution with the Toeplitz-block-Toeplitz influence matrix is applied
by FFT on a zero-padded grid (DC-FFT, Liu, Wang & Liu 2000, Wear 243:101-111),
batched over patches (``scipy.fft`` on the CPU).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

__all__ = [
    "element_integrals",
    "influence_coefficients",
    "ConvolutionPlan",
]


def _xasinh(a, b):
    """``a * asinh(b / |a|)`` with the limit 0 at ``a = 0``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    absa = np.abs(a)
    safe = np.where(absa > 0.0, absa, 1.0)
    return np.where(absa > 0.0, a * np.arcsinh(b / safe), 0.0)


def element_integrals(x, y, dx, dy):
    """Integrals of ``1/rho``, ``X^2/rho^3``, ``Y^2/rho^3`` and ``XY/rho^3`` over
    the element ``[-dx/2, dx/2] x [-dy/2, dy/2]`` at field points ``(x, y)`` [m].

    All arguments broadcast. Returns ``(I1, Ixx, Iyy, Ixy)`` [m].
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    hx = 0.5 * np.asarray(dx, dtype=np.float64)
    hy = 0.5 * np.asarray(dy, dtype=np.float64)
    I1 = np.zeros(np.broadcast(x, y, hx, hy).shape)
    Ixx = np.zeros_like(I1)
    Iyy = np.zeros_like(I1)
    Ixy = np.zeros_like(I1)
    for sx, X in ((1.0, x + hx), (-1.0, x - hx)):
        for sy, Y in ((1.0, y + hy), (-1.0, y - hy)):
            sgn = sx * sy
            fyy = _xasinh(X, Y)          # primitive of Y^2/rho^3
            fxx = _xasinh(Y, X)          # primitive of X^2/rho^3
            I1 = I1 + sgn * (fxx + fyy)
            Ixx = Ixx + sgn * fxx
            Iyy = Iyy + sgn * fyy
            Ixy = Ixy - sgn * np.hypot(X, Y)
    return I1, Ixx, Iyy, Ixy


def influence_coefficients(mx, my, dx, dy, G, nu):
    """Relative-displacement influence coefficients [m/Pa] of an element at the
    element offset ``(mx, my)`` (field centre minus load centre in cells).

    Returns ``(Knn, Kxx, Kyy, Kxy)`` (``Kyx = Kxy``), broadcast over the inputs.
    """
    I1, Ixx, Iyy, Ixy = element_integrals(np.asarray(mx) * dx, np.asarray(my) * dy, dx, dy)
    f = 1.0 / (np.pi * np.asarray(G, dtype=np.float64))
    nu = np.asarray(nu, dtype=np.float64)
    Knn = f * (1.0 - nu) * I1
    Kxx = f * ((1.0 - nu) * I1 + nu * Ixx)
    Kyy = f * ((1.0 - nu) * I1 + nu * Iyy)
    Kxy = f * nu * Ixy
    return Knn, Kxx, Kyy, Kxy


@dataclass(frozen=True, eq=False)
class ConvolutionPlan:
    """FFT images of the influence kernels for a batch of equal-size grids.

    ``extend_x`` adds one field row on each side along x (``ix = -1`` and
    ``ix = nx``), which the rolling-contact slip needs (displacement at the
    leading and trailing neighbours of every element).

    Attributes
    ----------
    nx, ny : grid size.
    px, py : padded FFT size.
    knn, kxx, kyy, kxy : complex ndarrays (n, px, py//2+1), FFT of the kernels.
    k0 : ndarray (n, 4) kernel values at offset (0, 0): Knn, Kxx, Kyy, Kxy [m/Pa].
    kline : ndarray (n, nx+1, 2) Kxx, Kyy at offsets (m, 0), m = 0..nx [m/Pa].
    """

    nx: int
    ny: int
    px: int
    py: int
    extend_x: bool
    knn: np.ndarray
    kxx: np.ndarray
    kyy: np.ndarray
    kxy: np.ndarray
    k0: np.ndarray
    kline: np.ndarray

    @classmethod
    def build(cls, nx, ny, dx, dy, G, nu, *, extend_x=True, tangential=True, workers=None):
        dx = np.atleast_1d(np.asarray(dx, dtype=np.float64))
        dy = np.atleast_1d(np.asarray(dy, dtype=np.float64))
        n = dx.shape[0]
        G = np.broadcast_to(np.asarray(G, dtype=np.float64), (n,))
        nu = np.broadcast_to(np.asarray(nu, dtype=np.float64), (n,))
        # any padding >= the offsets' span is exact; pick FFT-friendly sizes
        px = sfft.next_fast_len(2 * nx + 2 if extend_x else 2 * nx, real=True)
        py = sfft.next_fast_len(2 * ny, real=True)
        mxr = nx if extend_x else nx - 1
        mx = np.arange(-mxr, mxr + 1)
        my = np.arange(-(ny - 1), ny)
        MX, MY = np.meshgrid(mx, my, indexing="ij")
        sh = (n, 1, 1)
        Knn, Kxx, Kyy, Kxy = influence_coefficients(
            MX[None], MY[None], dx.reshape(sh), dy.reshape(sh), G.reshape(sh), nu.reshape(sh)
        )
        ix = np.mod(mx, px)
        iy = np.mod(my, py)

        def image(K):
            pad = np.zeros((n, px, py))
            pad[:, ix[:, None], iy[None, :]] = K
            return sfft.rfft2(pad, axes=(1, 2), workers=workers)

        knn = image(Knn)
        if tangential:
            kxx, kyy, kxy = image(Kxx), image(Kyy), image(Kxy)
        else:
            kxx = kyy = kxy = None
        c0 = (mxr, ny - 1)
        k0 = np.stack([Knn[:, c0[0], c0[1]], Kxx[:, c0[0], c0[1]], Kyy[:, c0[0], c0[1]], Kxy[:, c0[0], c0[1]]], axis=1)
        m = np.arange(0, nx + 1)
        _, Lxx, Lyy, _ = influence_coefficients(
            m[None, :], 0.0, dx[:, None], dy[:, None], G[:, None], nu[:, None]
        )
        kline = np.stack([Lxx, Lyy], axis=2)
        return cls(nx, ny, px, py, extend_x, knn, kxx, kyy, kxy, k0, kline)

    # -- products -----------------------------------------------------------
    def _fwd(self, p, workers=None):
        return sfft.rfft2(p, s=(self.px, self.py), axes=(1, 2), workers=workers)

    def _back(self, F, workers=None):
        out = sfft.irfft2(F, s=(self.px, self.py), axes=(1, 2), workers=workers)
        if self.extend_x:
            # field rows ix = -1 .. nx  (index -1 wraps to px-1)
            return np.concatenate([out[:, -1:, : self.ny], out[:, : self.nx + 1, : self.ny]], axis=1)
        return out[:, : self.nx, : self.ny]

    def normal(self, p, workers=None):
        """Normal displacement ``u_n`` [m] of pressures ``p`` (n, nx, ny) [Pa]."""
        return self._back(self.knn * self._fwd(p, workers), workers)

    def tangential(self, px, py, workers=None):
        """Tangential displacements ``(u_x, u_y)`` [m] of tractions (n, nx, ny) [Pa]."""
        Fx = self._fwd(px, workers)
        Fy = self._fwd(py, workers)
        ux = self._back(self.kxx * Fx + self.kxy * Fy, workers)
        uy = self._back(self.kxy * Fx + self.kyy * Fy, workers)
        return ux, uy


def _pow2(n):
    return 1 << int(np.ceil(np.log2(max(int(n), 2))))


def device_per_patch(a, n, dev):
    """``a`` broadcast to (n,) as a float64 Warp array on ``dev`` (a per-patch input of the
    device plans' kernels)."""
    from ..._warp import warp

    wp = warp()
    return wp.array(np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), (n,))),
                    dtype=wp.float64, device=dev)


def device_fft_buffers(n, nx, px, py, dev):
    """The work arrays of the device plans' DC-FFT products (complex as vec2d): the rows of
    the loaded grid ``ca`` (n, nx, Py) and the transposed spectra ``t``, ``s`` (n, Py, Px)."""
    from ..._warp import warp

    wp = warp()
    c2 = wp.vec2d
    return (wp.zeros((n, nx, py), dtype=c2, device=dev), wp.zeros((n, py, px), dtype=c2, device=dev),
            wp.zeros((n, py, px), dtype=c2, device=dev))


def _device_fft_sizes(nx, ny):
    """Padded transform sizes of :class:`DeviceRollingPlan`: powers of two that hold
    the offsets -nx..nx (plus the field rows -1, nx) and -(ny-1)..ny-1, at least
    16 (the tile FFT needs two elements per thread of an 8-thread block)."""
    return max(_pow2(2 * nx + 2), 16), max(_pow2(2 * ny), 16)


_FFT_KERNELS = {}

FFT_ROWS_PER_BLOCK = 1
"""Rows of a tile-FFT block in :class:`DeviceRollingPlan` (a tuning knob: each
value compiles its own FFT kernels; benchmarks/profile_exact.py compares them)."""


def _row_fft_kernel(n_fft, rows=1):
    from ...kernels import exact as kn

    key = (int(n_fft), int(rows))
    if key not in _FFT_KERNELS:
        _FFT_KERNELS[key] = kn.make_row_fft(*key)
    return _FFT_KERNELS[key]


class DeviceRollingPlan:
    """The steady-rolling product ``B p = (u_I - u_I')/dq`` on a Warp device:
    DC-FFT with Warp tile FFTs (power-of-two padded sizes), batched over patches.

    Both traction components go through one complex transform (``p_x + i p_y``;
    the spectra of the two real fields are separated in the spectral product),
    and only the rows that hold data are transformed: the forward transform along
    y covers the ``nx`` loaded rows, the inverse one the ``nx + 2`` field rows
    (x index -1 .. nx). The kernels' spectra are real (Kxx, Kyy even, Kxy odd in
    both offsets), so one quarter of each is kept; they are computed on the
    device (closed-form element integrals, then the same transforms).

    Layout: tractions (n, nx, Py) -> FFT along y -> tile transpose to (n, Py, Px)
    -> FFT along x -> spectral product -> inverse FFT along x -> tile transpose
    to the field rows ``cb`` (n, nx + 2, Py) -> inverse FFT along y. After
    :meth:`apply`, ``cb[k, 1 + i, j] = (u_x + i u_y)`` at x index i, y index j."""

    def __init__(self, nx, ny, dx, dy, G, nu, device, rows_per_block=None):
        from ..._warp import get_device, warp
        from ...kernels import exact as kn

        wp = warp()
        self.wp = wp
        self.dev = dev = get_device(device)
        dx = np.atleast_1d(np.asarray(dx, dtype=np.float64))
        dy = np.broadcast_to(np.asarray(dy, dtype=np.float64), dx.shape)
        n = dx.shape[0]
        self.n, self.nx, self.ny = n, nx, ny
        px, py = _device_fft_sizes(nx, ny)
        self.px, self.py = px, py
        self.rows = int(FFT_ROWS_PER_BLOCK if rows_per_block is None else rows_per_block)
        self.fft_y = _row_fft_kernel(py, self.rows)
        self.fft_x = _row_fft_kernel(px, self.rows)
        tt = int(kn.TT)
        self._tiles_fwd = (n, -(-nx // tt), -(-py // tt))
        self._tiles_inv = (n, -(-py // tt), -(-(nx + 1) // tt))
        self._tiles_k = (n, -(-px // tt), -(-py // tt))

        def f64(a):
            return device_per_patch(a, n, dev)

        c2 = wp.vec2d
        self.ca, self.t, self.s = device_fft_buffers(n, nx, px, py, dev)
        self.u = wp.zeros((n, py, px), dtype=c2, device=dev)
        self.cb = wp.zeros((n, nx + 2, py), dtype=c2, device=dev)
        self.inv_dx = f64(1.0 / dx)
        # kernels' spectra: (Kxx + i Kyy) and (Kxy + 0 i) on the padded grid, 2D transforms
        kab = wp.zeros((n, px, py), dtype=c2, device=dev)
        kc = wp.zeros((n, px, py), dtype=c2, device=dev)
        wp.launch(kn.influence_pad, dim=(n, px, py), inputs=[f64(dx), f64(dy), f64(G), f64(nu), nx, ny],
                  outputs=[kab, kc], device=dev)
        q = (n, py // 2 + 1, px // 2 + 1)
        self.kxx = wp.zeros(q, dtype=wp.float64, device=dev)
        self.kyy = wp.zeros(q, dtype=wp.float64, device=dev)
        self.kxy = wp.zeros(q, dtype=wp.float64, device=dev)
        for a, tr in ((kab, self.s), (kc, self.u)):
            self._rows(self.fft_y, a, a, 0)
            wp.launch_tiled(kn.transpose_tiles, dim=self._tiles_k, inputs=[a, tr, 0], block_dim=256, device=dev)
            self._rows(self.fft_x, tr, tr, 0)
        wp.launch(kn.spectra_quarter, dim=q, inputs=[self.s, self.u, 1.0 / (px * py)],
                  outputs=[self.kxx, self.kyy, self.kxy], device=dev)
        del kab, kc
        self.count = 0
        self.final = None          # set by the device solver: its final state (device arrays)

    def _rows(self, kern, src, dst, inverse):
        shp = src.shape
        length = shp[-1]
        rows = int(np.prod(shp[:-1]))
        a2 = src.reshape((rows, length))
        b2 = a2 if dst is src else dst.reshape((rows, length))
        self.wp.launch_tiled(kern, dim=[-(-rows // self.rows)], inputs=[a2, b2, int(inverse)],
                             block_dim=max(8, length // 8) * self.rows, device=self.dev)

    def apply(self, v4, inside, full=False):
        """Field rows of ``B v4``: ``self.cb`` holds ``u_x + i u_y`` of the tractions
        ``v4`` (n, 2, nx, ny) masked by ``inside`` (n, nx, ny); x index -1 only when
        ``full``. Returns ``self.cb``."""
        from ...kernels import exact as kn

        wp, dev = self.wp, self.dev
        self.count += 1
        wp.launch(kn.pack_tractions, dim=(self.n, self.nx, self.py), inputs=[v4, inside], outputs=[self.ca],
                  device=dev)
        self._rows(self.fft_y, self.ca, self.ca, 0)
        wp.launch_tiled(kn.transpose_tiles, dim=self._tiles_fwd, inputs=[self.ca, self.t, 0], block_dim=256,
                        device=dev)
        self._rows(self.fft_x, self.t, self.s, 0)
        wp.launch(kn.spectral_quarter, dim=self.kxx.shape, inputs=[self.kxx, self.kyy, self.kxy, self.s],
                  outputs=[self.u], device=dev)
        self._rows(self.fft_x, self.u, self.u, 1)
        wp.launch_tiled(kn.transpose_tiles, dim=self._tiles_inv, inputs=[self.u, self.cb, 1], block_dim=256,
                        device=dev)
        if full:
            wp.launch(kn.copy_wrap_row, dim=(self.n, self.py), inputs=[self.u], outputs=[self.cb], device=dev)
        self._rows(self.fft_y, self.cb, self.cb, 1)
        return self.cb

    def field_rows(self, v4):
        """All field rows (x index -1 .. nx) of the unmasked tractions ``v4``
        (n, 2, nx, ny) (device array): ``self.cb``, as :meth:`apply` leaves it."""
        ones = self.wp.full((self.n, self.nx, self.ny), 1, dtype=self.wp.int32, device=self.dev)
        return self.apply(v4, ones, full=True)

    def tangential(self, px, py):
        """Tangential displacements ``(u_x, u_y)`` [m], each (n, nx + 2, ny) on the
        field rows x index -1 .. nx, of tractions (n, nx, ny) [Pa] (host arrays):
        the same as :meth:`ConvolutionPlan.tangential` with ``extend_x``."""
        wp = self.wp
        v = wp.array(np.ascontiguousarray(np.stack([px, py], axis=1), dtype=np.float64), dtype=wp.float64,
                     device=self.dev)
        cb = self.field_rows(v).numpy()[:, :, : self.ny]
        return cb[..., 0].copy(), cb[..., 1].copy()
