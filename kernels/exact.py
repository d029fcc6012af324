"""Warp kernels of the exact (half-space) contact solver (railwear.contact.exact).

* ``precond_march``: one thread per (patch, strip y = const) marches the strip
  from the leading edge (ix = nx-1) to the trailing edge, inverting the
  strip-bidiagonal near field of the semi-smooth Newton Jacobian (the GMRES
  preconditioner), with each element's 2x2 stick/slip block solved exactly.
* device path: ``influence_pad`` and ``spectra_quarter`` (the kernels' real
  spectra, built on the device), ``make_row_fft`` (tile FFTs of rows),
  ``pack_tractions``, ``transpose_tiles``, ``spectral_quarter``,
  ``copy_wrap_row`` (the DC-FFT product of the rolling operator, both traction
  components in one complex transform), ``ssn_residual``, ``strip_norms``,
  ``jacobian_elements`` (Newton residual and Jacobian products, reading the
  product's field rows), and batched vector kernels for GMRES (``multi_dot``,
  ``multi_axpy``, ``scale_rows``, ``normalize_rows``, ``axpy_rows``,
  ``select_rows``); ``slip_fields`` (the solution's slip, power density and
  checks, per strip).
* normal problem on the device: ``normal_influence_pad``, ``normal_spectrum``
  (the real spectrum of Knn, built on the device), ``pack_pressure``,
  ``scale_spectrum`` (its DC-FFT product, with the row FFTs and tile transposes
  above), and the Polonsky-Keer CG steps ``ncg_gap``, ``ncg_center``,
  ``ncg_direction``, ``ncg_step_sums``, ``ncg_update``, ``ncg_scale``,
  ``ncg_finish`` (one thread per strip, per-patch sums by atomic adds).
"""

import warp as wp


@wp.kernel
def precond_march(
    v: wp.array4d(dtype=wp.float64),
    state: wp.array3d(dtype=wp.int32),
    zx: wp.array3d(dtype=wp.float64),
    zy: wp.array3d(dtype=wp.float64),
    kappa: wp.array3d(dtype=wp.float64),
    r: wp.array3d(dtype=wp.float64),
    dd: wp.array2d(dtype=wp.float64),
    out: wp.array4d(dtype=wp.float64),
):
    """Apply the inverse of the near-field (strip-bidiagonal) approximation of
    the semi-smooth Newton Jacobian: B ~ D (p_I - p_I'), I' the leading neighbour.

    v, out: (n, 2, nx, ny); state 0 outside, 1 stick, 2 slip; (zx, zy) unit
    trial-traction direction and kappa = g/|z| in slip elements; r the
    element scaling; dd[k] = (Dxx, Dyy) of patch k. One thread per strip."""
    k, j = wp.tid()
    nx = v.shape[2]
    dxx = dd[k, 0]
    dyy = dd[k, 1]
    # the leading neighbour's result and state stay in registers along the march
    px_ = wp.float64(0.0)
    py_ = wp.float64(0.0)
    pst = int(0)
    for t in range(nx):
        i = nx - 1 - t
        st = state[k, i, j]
        vx = v[k, 0, i, j]
        vy = v[k, 1, i, j]
        lx = wp.float64(0.0)
        ly = wp.float64(0.0)
        if pst > 0:
            lx = px_
            ly = py_
        ox = vx
        oy = vy
        if st == 1:
            ri = r[k, i, j]
            ox = vx / (ri * dxx) + lx
            oy = vy / (ri * dyy) + ly
        elif st == 2:
            ri = r[k, i, j]
            ka = kappa[k, i, j]
            ex = zx[k, i, j]
            ey = zy[k, i, j]
            # P = I - e e^T ; M = (I - ka P) + ka ri P D ; rhs = v + ka ri P D l
            p11 = wp.float64(1.0) - ex * ex
            p12 = -ex * ey
            p22 = wp.float64(1.0) - ey * ey
            m11 = wp.float64(1.0) - ka * p11 + ka * ri * p11 * dxx
            m12 = -ka * p12 + ka * ri * p12 * dyy
            m21 = -ka * p12 + ka * ri * p12 * dxx
            m22 = wp.float64(1.0) - ka * p22 + ka * ri * p22 * dyy
            bx = vx + ka * ri * (p11 * dxx * lx + p12 * dyy * ly)
            by = vy + ka * ri * (p12 * dxx * lx + p22 * dyy * ly)
            det = m11 * m22 - m12 * m21
            ox = (m22 * bx - m12 * by) / det
            oy = (m11 * by - m21 * bx) / det
        out[k, 0, i, j] = ox
        out[k, 1, i, j] = oy
        px_ = ox
        py_ = oy
        pst = st


# ---------------------------------------------------------------------------
# device path (CUDA): DC-FFT products with tile FFTs, batched Newton-GMRES helpers
# ---------------------------------------------------------------------------
def make_row_fft(n_fft: int, rows: int):
    """Kernel transforming ``rows`` rows of length ``n_fft`` per block from ``src``
    into ``dst`` (the same array for in place): forward when ``inverse == 0``,
    unnormalised inverse else. Launch with
    ``wp.launch_tiled(k, dim=[ceil(R / rows)], inputs=[src, dst, inverse], block_dim=...)``."""

    @wp.kernel(enable_backward=False, module="unique")
    def row_fft(src: wp.array2d(dtype=wp.vec2d), dst: wp.array2d(dtype=wp.vec2d), inverse: int):
        i = wp.tid()
        t = wp.tile_load(src, shape=(rows, n_fft), offset=(i * rows, 0))
        if inverse == 0:
            wp.tile_fft(t)
        else:
            wp.tile_ifft(t)
        wp.tile_store(dst, t, offset=(i * rows, 0))

    return row_fft


TT = wp.constant(32)     # edge of the square tiles of the transposes


@wp.func
def _asinh(z: wp.float64):
    """asinh(z) to full float64 accuracy (series near 0, logarithm elsewhere)."""
    az = wp.abs(z)
    r = wp.float64(0.0)
    if az < wp.float64(1.0e-2):
        z2 = az * az
        r = az * (wp.float64(1.0) + z2 * (wp.float64(-1.0 / 6.0) + z2 * (wp.float64(3.0 / 40.0)
                  + z2 * (wp.float64(-15.0 / 336.0) + z2 * wp.float64(105.0 / 3456.0)))))
    else:
        r = wp.log(az + wp.sqrt(az * az + wp.float64(1.0)))
    if z < wp.float64(0.0):
        r = -r
    return r


@wp.func
def _xasinh(a: wp.float64, b: wp.float64):
    """a asinh(b/|a|), 0 at a = 0 (the corner primitives of the element integrals)."""
    r = wp.float64(0.0)
    if a != wp.float64(0.0):
        r = a * _asinh(b / wp.abs(a))
    return r


@wp.kernel
def influence_pad(
    dx: wp.array(dtype=wp.float64),
    dy: wp.array(dtype=wp.float64),
    G: wp.array(dtype=wp.float64),
    nu: wp.array(dtype=wp.float64),
    nx: int,
    ny: int,
    kab: wp.array3d(dtype=wp.vec2d),
    kc: wp.array3d(dtype=wp.vec2d),
):
    """The tangential influence kernels on the zero-padded (n, Px, Py) grid of the
    DC-FFT (offsets -nx..nx along x, -(ny-1)..ny-1 along y, wrapped): kab = (Kxx,
    Kyy), kc = (Kxy, 0) [m/Pa]. Closed forms as in railwear.contact.exact.influence."""
    k, i, j = wp.tid()
    px = kab.shape[1]
    py = kab.shape[2]
    mx = i
    if i > nx:
        mx = i - px
    my = j
    if j > ny - 1:
        my = j - py
    kxx = wp.float64(0.0)
    kyy = wp.float64(0.0)
    kxy = wp.float64(0.0)
    if mx >= -nx and my >= -(ny - 1):
        hx = wp.float64(0.5) * dx[k]
        hy = wp.float64(0.5) * dy[k]
        x = wp.float64(mx) * dx[k]
        y = wp.float64(my) * dy[k]
        i1 = wp.float64(0.0)
        ixx = wp.float64(0.0)
        iyy = wp.float64(0.0)
        ixy = wp.float64(0.0)
        for cx in range(2):
            sx = wp.float64(1.0 - 2.0 * float(cx))
            X = x + sx * hx
            for cy in range(2):
                sy = wp.float64(1.0 - 2.0 * float(cy))
                Y = y + sy * hy
                sg = sx * sy
                fyy = _xasinh(X, Y)
                fxx = _xasinh(Y, X)
                i1 = i1 + sg * (fxx + fyy)
                ixx = ixx + sg * fxx
                iyy = iyy + sg * fyy
                ixy = ixy - sg * wp.sqrt(X * X + Y * Y)
        f = wp.float64(1.0) / (wp.float64(3.141592653589793) * G[k])
        n = nu[k]
        kxx = f * ((wp.float64(1.0) - n) * i1 + n * ixx)
        kyy = f * ((wp.float64(1.0) - n) * i1 + n * iyy)
        kxy = f * n * ixy
    kab[k, i, j] = wp.vec2d(kxx, kyy)
    kc[k, i, j] = wp.vec2d(kxy, wp.float64(0.0))


@wp.kernel
def spectra_quarter(
    sab: wp.array3d(dtype=wp.vec2d),
    sc: wp.array3d(dtype=wp.vec2d),
    scale: wp.float64,
    kxx: wp.array3d(dtype=wp.float64),
    kyy: wp.array3d(dtype=wp.float64),
    kxy: wp.array3d(dtype=wp.float64),
):
    """One quarter (0..Py/2, 0..Px/2) of the real spectra of Kxx, Kyy (even in both
    axes) and Kxy (odd in both) from the transposed (n, Py, Px) transforms of
    influence_pad's arrays, times ``scale`` (the inverse transform's 1/(Px Py)).
    Kxy is exactly zero on the lines where a frequency is its own mirror."""
    k, a, b = wp.tid()
    py = sab.shape[1]
    px = sab.shape[2]
    s = sab[k, a, b]
    kxx[k, a, b] = s[0] * scale
    kyy[k, a, b] = s[1] * scale
    c = sc[k, a, b][0] * scale
    if a == 0 or 2 * a == py or b == 0 or 2 * b == px:
        c = wp.float64(0.0)
    kxy[k, a, b] = c


@wp.kernel
def pack_tractions(
    v: wp.array4d(dtype=wp.float64),
    inside: wp.array3d(dtype=wp.int32),
    c: wp.array3d(dtype=wp.vec2d),
):
    """c (n, nx, Py) = (v_x + i v_y) masked by inside, zero for y indices >= ny:
    both real traction components in one complex transform."""
    k, i, j = wp.tid()
    ny = v.shape[3]
    ax = wp.float64(0.0)
    ay = wp.float64(0.0)
    if j < ny:
        if inside[k, i, j] != 0:
            ax = v[k, 0, i, j]
            ay = v[k, 1, i, j]
    c[k, i, j] = wp.vec2d(ax, ay)


@wp.kernel
def transpose_tiles(a: wp.array3d(dtype=wp.vec2d), b: wp.array3d(dtype=wp.vec2d), shift: int):
    """b[k, q + shift, p] = a[k, p, q] on TT x TT tiles (tile (k, bp, bq) covers
    p in bp*TT.., q in bq*TT..); parts outside a read as zero, outside b are dropped."""
    k, bp, bq = wp.tid()
    t = wp.tile_load(a[k], shape=(TT, TT), offset=(bp * TT, bq * TT))
    wp.tile_store(b[k], wp.tile_transpose(t), offset=(bq * TT + shift, bp * TT))


@wp.kernel
def copy_wrap_row(u: wp.array3d(dtype=wp.vec2d), cb: wp.array3d(dtype=wp.vec2d)):
    """cb[k, 0, j] = u[k, j, Px-1]: the field row x index -1 of the extended output."""
    k, j = wp.tid()
    cb[k, 0, j] = u[k, j, u.shape[2] - 1]


@wp.func
def _conj(a: wp.vec2d):
    return wp.vec2d(a[0], -a[1])


@wp.kernel
def spectral_quarter(
    kxx: wp.array3d(dtype=wp.float64),
    kyy: wp.array3d(dtype=wp.float64),
    kxy: wp.array3d(dtype=wp.float64),
    s: wp.array3d(dtype=wp.vec2d),
    u: wp.array3d(dtype=wp.vec2d),
):
    """u = Ux + i Uy from s = FFT(p_x + i p_y) on the transposed (n, Py, Px) grid:
    P_x = (S(f) + conj S(-f))/2, P_y = (S(f) - conj S(-f))/(2i), U = K P. One thread
    per quarter frequency (a, b) handles the four mirror points (+-a, +-b), reading
    each kernel value once (Kxx, Kyy even, Kxy odd in both frequencies)."""
    k, a, b = wp.tid()
    py = s.shape[1]
    px = s.shape[2]
    a1 = (py - a) % py
    b1 = (px - b) % px
    cxx = kxx[k, a, b]
    cyy = kyy[k, a, b]
    cxy0 = kxy[k, a, b]
    half = wp.float64(0.5)
    for qa in range(2):
        ia = a
        ma = a1
        sa = wp.float64(1.0)
        if qa == 1:
            ia = a1
            ma = a
            sa = wp.float64(-1.0)
        for qb in range(2):
            ib = b
            mb = b1
            sb = wp.float64(1.0)
            if qb == 1:
                ib = b1
                mb = b
                sb = wp.float64(-1.0)
            c = s[k, ia, ib]
            cm = _conj(s[k, ma, mb])
            X = (c + cm) * half
            d = (c - cm) * half
            Y = wp.vec2d(d[1], -d[0])
            cxy = sa * sb * cxy0
            ux = X * cxx + Y * cxy
            uy = X * cxy + Y * cyy
            u[k, ia, ib] = wp.vec2d(ux[0] - uy[1], ux[1] + uy[0])


@wp.func
def _rolling_b(cb: wp.array3d(dtype=wp.vec2d), inv_dx: wp.array(dtype=wp.float64), k: int, i: int, j: int):
    """B v at element (i, j): (u_I - u_I')/dq from the extended field rows (row 1+i = x index i)."""
    d = (cb[k, i + 1, j] - cb[k, i + 2, j]) * inv_dx[k]
    return d


@wp.kernel
def ssn_residual(
    p: wp.array4d(dtype=wp.float64),
    cb: wp.array3d(dtype=wp.vec2d),
    inv_dx: wp.array(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float64),
    wy: wp.array3d(dtype=wp.float64),
    g: wp.array3d(dtype=wp.float64),
    rr: wp.array3d(dtype=wp.float64),
    inside: wp.array3d(dtype=wp.int32),
    f: wp.array4d(dtype=wp.float64),
    state: wp.array3d(dtype=wp.int32),
    ex: wp.array3d(dtype=wp.float64),
    ey: wp.array3d(dtype=wp.float64),
    kappa: wp.array3d(dtype=wp.float64),
):
    """F = p - Proj(p - r s), s = w + B p (B p from the product's field rows cb);
    state 0 outside, 1 stick, 2 slip."""
    k, i, j = wp.tid()
    px = p[k, 0, i, j]
    py = p[k, 1, i, j]
    st = 0
    fx = px
    fy = py
    e0 = wp.float64(0.0)
    e1 = wp.float64(0.0)
    ka = wp.float64(0.0)
    if inside[k, i, j] != 0:
        r = rr[k, i, j]
        bp = _rolling_b(cb, inv_dx, k, i, j)
        zx = px - r * (wx[k, i, j] + bp[0])
        zy = py - r * (wy[k, i, j] + bp[1])
        zn = wp.sqrt(zx * zx + zy * zy)
        gi = g[k, i, j]
        if zn > wp.float64(0.0):
            e0 = zx / zn
            e1 = zy / zn
        if zn > gi:
            st = 2
            ka = gi / zn
            fx = px - gi * e0
            fy = py - gi * e1
        else:
            st = 1
            fx = px - zx
            fy = py - zy
    f[k, 0, i, j] = fx
    f[k, 1, i, j] = fy
    state[k, i, j] = st
    ex[k, i, j] = e0
    ey[k, i, j] = e1
    kappa[k, i, j] = ka


@wp.kernel
def strip_norms(f: wp.array4d(dtype=wp.float64), sumsq: wp.array(dtype=wp.float64),
                fmax: wp.array2d(dtype=wp.float64)):
    """Per patch: sum of |F|^2 (atomic over strips) and per-strip max |F|."""
    k, j = wp.tid()
    nx = f.shape[2]
    s = wp.float64(0.0)
    m = wp.float64(0.0)
    for i in range(nx):
        a = f[k, 0, i, j]
        b = f[k, 1, i, j]
        q = a * a + b * b
        s = s + q
        m = wp.max(m, q)
    wp.atomic_add(sumsq, k, s)
    fmax[k, j] = wp.sqrt(m)


@wp.kernel
def jacobian_elements(
    v: wp.array4d(dtype=wp.float64),
    cb: wp.array3d(dtype=wp.vec2d),
    inv_dx: wp.array(dtype=wp.float64),
    state: wp.array3d(dtype=wp.int32),
    ex: wp.array3d(dtype=wp.float64),
    ey: wp.array3d(dtype=wp.float64),
    kappa: wp.array3d(dtype=wp.float64),
    rr: wp.array3d(dtype=wp.float64),
    out: wp.array4d(dtype=wp.float64),
):
    """J v: stick r B v; slip v - kappa P (v - r B v); outside v (B v from cb)."""
    k, i, j = wp.tid()
    vx = v[k, 0, i, j]
    vy = v[k, 1, i, j]
    st = state[k, i, j]
    r = rr[k, i, j]
    ox = vx
    oy = vy
    if st == 1:
        bv = _rolling_b(cb, inv_dx, k, i, j)
        ox = r * bv[0]
        oy = r * bv[1]
    elif st == 2:
        bv = _rolling_b(cb, inv_dx, k, i, j)
        tx = vx - r * bv[0]
        ty = vy - r * bv[1]
        e0 = ex[k, i, j]
        e1 = ey[k, i, j]
        d = e0 * tx + e1 * ty
        ka = kappa[k, i, j]
        ox = vx - ka * (tx - d * e0)
        oy = vy - ka * (ty - d * e1)
    out[k, 0, i, j] = ox
    out[k, 1, i, j] = oy


@wp.kernel
def multi_dot(V: wp.array3d(dtype=wp.float64), w: wp.array2d(dtype=wp.float64), S: int,
              h: wp.array2d(dtype=wp.float64)):
    """h[k, q] += partial sums of V[q, k, :] . w[k, :]; launch dim (n, nv, S):
    thread (k, q, s) sums the elements l = s, s + S, ... (neighbouring threads read
    neighbouring elements)."""
    k, q, s = wp.tid()
    L = w.shape[1]
    a = wp.float64(0.0)
    l = s
    while l < L:
        a = a + V[q, k, l] * w[k, l]
        l = l + S
    wp.atomic_add(h, k, q, a)


@wp.kernel
def multi_axpy(V: wp.array3d(dtype=wp.float64), h: wp.array2d(dtype=wp.float64), nv: int, sign: wp.float64,
               w: wp.array2d(dtype=wp.float64)):
    """w[k, l] += sign * sum_{q < nv} h[k, q] V[q, k, l]."""
    k, l = wp.tid()
    a = wp.float64(0.0)
    for q in range(nv):
        a = a + h[k, q] * V[q, k, l]
    w[k, l] = w[k, l] + sign * a


@wp.kernel
def scale_rows(a: wp.array2d(dtype=wp.float64), f: wp.array(dtype=wp.float64), out: wp.array2d(dtype=wp.float64)):
    k, l = wp.tid()
    out[k, l] = a[k, l] * f[k]


@wp.kernel
def normalize_rows(a: wp.array2d(dtype=wp.float64), sumsq: wp.array2d(dtype=wp.float64),
                   out: wp.array2d(dtype=wp.float64)):
    """out[k] = a[k] / sqrt(sumsq[k, 0]) (0 where the norm is 0)."""
    k, l = wp.tid()
    q = sumsq[k, 0]
    f = wp.float64(0.0)
    if q > wp.float64(0.0):
        f = wp.float64(1.0) / wp.sqrt(q)
    out[k, l] = a[k, l] * f


@wp.kernel
def axpy_rows(x: wp.array2d(dtype=wp.float64), d: wp.array2d(dtype=wp.float64), alpha: wp.array(dtype=wp.float64),
              out: wp.array2d(dtype=wp.float64)):
    k, l = wp.tid()
    out[k, l] = x[k, l] + alpha[k] * d[k, l]


@wp.kernel
def select_rows(take: wp.array(dtype=wp.int32), src: wp.array2d(dtype=wp.float64), dst: wp.array2d(dtype=wp.float64)):
    k, l = wp.tid()
    if take[k] != 0:
        dst[k, l] = src[k, l]


@wp.kernel
def slip_fields(
    p: wp.array4d(dtype=wp.float64),
    cb: wp.array3d(dtype=wp.vec2d),
    inv_dx: wp.array(dtype=wp.float64),
    wx: wp.array3d(dtype=wp.float64),
    wy: wp.array3d(dtype=wp.float64),
    wyc: wp.array3d(dtype=wp.float64),
    g: wp.array3d(dtype=wp.float64),
    inside: wp.array3d(dtype=wp.int32),
    state: wp.array3d(dtype=wp.int32),
    V: wp.array(dtype=wp.float64),
    xc: wp.array2d(dtype=wp.float64),
    yc: wp.array2d(dtype=wp.float64),
    s: wp.array4d(dtype=wp.float64),
    power: wp.array3d(dtype=wp.float64),
    sup: wp.array4d(dtype=wp.float64),
    part: wp.array3d(dtype=wp.float64),
):
    """The solution's slip fields and checks from the final tractions ``p`` and the
    displacement field rows ``cb`` (x index -1..nx) of the product: the device
    counterpart of the host assembly in railwear.contact.exact.backends.HostBackend.slip_fields.

    s (n, 2, nx, ny): centred slip velocity (V times the slip, 0 where its power
    would be negative); power = -(q . s); sup (n, 2, nx, ny): upwind slip
    velocity. part (n, ny, 8), per strip: sum qx, sum qy, sum (x qy - y qx),
    elements inside, stick elements, max |upwind slip| in stick, max
    |q + g s/|s|| in slip, max (|q| - g)+. One thread per strip."""
    k, j = wp.tid()
    nx = p.shape[2]
    f = inv_dx[k]
    vk = V[k]
    yj = yc[k, j]
    zero = wp.float64(0.0)
    a0 = zero
    a1 = zero
    a2 = zero
    a3 = zero
    a4 = zero
    m5 = zero
    m6 = zero
    m7 = zero
    for i in range(nx):
        qx = p[k, 0, i, j]
        qy = p[k, 1, i, j]
        um = cb[k, i, j]
        u0 = cb[k, i + 1, j]
        u1 = cb[k, i + 2, j]
        sux = wx[k, i, j] + (u0[0] - u1[0]) * f
        suy = wy[k, i, j] + (u0[1] - u1[1]) * f
        scx = wx[k, i, j] + (um[0] - u1[0]) * (wp.float64(0.5) * f)
        scy = wyc[k, i, j] + (um[1] - u1[1]) * (wp.float64(0.5) * f)
        ins = inside[k, i, j] != 0
        slip = ins and state[k, i, j] == 2
        sx = zero
        sy = zero
        if ins and qx * scx + qy * scy <= zero:
            sx = scx * vk
            sy = scy * vk
        s[k, 0, i, j] = sx
        s[k, 1, i, j] = sy
        power[k, i, j] = -(qx * sx + qy * sy)
        sup[k, 0, i, j] = sux * vk
        sup[k, 1, i, j] = suy * vk
        a0 = a0 + qx
        a1 = a1 + qy
        a2 = a2 + xc[k, i] * qy - yj * qx
        gi = g[k, i, j]
        smag = wp.sqrt(sux * sux + suy * suy)
        if ins:
            a3 = a3 + wp.float64(1.0)
            if not slip:
                a4 = a4 + wp.float64(1.0)
                m5 = wp.max(m5, smag)
        if slip:
            d = smag
            if d <= zero:
                d = wp.float64(1.0)
            dx_ = qx + gi * sux / d
            dy_ = qy + gi * suy / d
            m6 = wp.max(m6, wp.sqrt(dx_ * dx_ + dy_ * dy_))
        m7 = wp.max(m7, wp.sqrt(qx * qx + qy * qy) - gi)
    part[k, j, 0] = a0
    part[k, j, 1] = a1
    part[k, j, 2] = a2
    part[k, j, 3] = a3
    part[k, j, 4] = a4
    part[k, j, 5] = m5
    part[k, j, 6] = m6
    part[k, j, 7] = m7


# ---------------------------------------------------------------------------
# the normal problem on the device: DC-FFT product of Knn (tile FFTs, the row
# transforms and tile transposes above) and the Polonsky-Keer CG steps
# ---------------------------------------------------------------------------
@wp.kernel
def normal_influence_pad(
    dx: wp.array(dtype=wp.float64),
    dy: wp.array(dtype=wp.float64),
    G: wp.array(dtype=wp.float64),
    nu: wp.array(dtype=wp.float64),
    nx: int,
    ny: int,
    kn: wp.array3d(dtype=wp.vec2d),
):
    """The normal influence kernel Knn = (1-nu)/(pi G) I1 [m/Pa] on the zero-padded (n, Px, Py)
    grid of the DC-FFT (offsets -(nx-1)..nx-1 along x, -(ny-1)..ny-1 along y, wrapped), as
    (Knn, 0); I1 the element integral of 1/rho (railwear.contact.exact.influence)."""
    k, i, j = wp.tid()
    px = kn.shape[1]
    py = kn.shape[2]
    mx = i
    if i > nx - 1:
        mx = i - px
    my = j
    if j > ny - 1:
        my = j - py
    knn = wp.float64(0.0)
    if mx >= -(nx - 1) and my >= -(ny - 1):
        hx = wp.float64(0.5) * dx[k]
        hy = wp.float64(0.5) * dy[k]
        x = wp.float64(mx) * dx[k]
        y = wp.float64(my) * dy[k]
        i1 = wp.float64(0.0)
        for cx in range(2):
            sx = wp.float64(1.0 - 2.0 * float(cx))
            X = x + sx * hx
            for cy in range(2):
                sy = wp.float64(1.0 - 2.0 * float(cy))
                Y = y + sy * hy
                i1 = i1 + sx * sy * (_xasinh(Y, X) + _xasinh(X, Y))
        knn = (wp.float64(1.0) - nu[k]) / (wp.float64(3.141592653589793) * G[k]) * i1
    kn[k, i, j] = wp.vec2d(knn, wp.float64(0.0))


@wp.kernel
def normal_spectrum(s: wp.array3d(dtype=wp.vec2d), scale: wp.float64, knn: wp.array3d(dtype=wp.float64)):
    """knn = Re(s) * scale: the real spectrum of the even kernel Knn on the transposed
    (n, Py, Px) grid, times the inverse transform's 1/(Px Py)."""
    k, a, b = wp.tid()
    knn[k, a, b] = s[k, a, b][0] * scale


@wp.kernel
def pack_pressure(p: wp.array3d(dtype=wp.float64), c: wp.array3d(dtype=wp.vec2d)):
    """c (n, nx, Py) = (p, 0), zero for y indices >= ny."""
    k, i, j = wp.tid()
    a = wp.float64(0.0)
    if j < p.shape[2]:
        a = p[k, i, j]
    c[k, i, j] = wp.vec2d(a, wp.float64(0.0))


@wp.kernel
def scale_spectrum(knn: wp.array3d(dtype=wp.float64), s: wp.array3d(dtype=wp.vec2d)):
    """s *= knn (the real spectrum of the normal kernel), in place."""
    k, a, b = wp.tid()
    s[k, a, b] = s[k, a, b] * knn[k, a, b]


# Per-patch scalars of the CG (sc, (n, NCG_SC)) and sums of one iteration (acc, (n, NCG_ACC)).
# sc: 0 N or approach, 1 cell area, 2 previous sum of gap^2, 3 conjugate flag, 4 active, 5 eps, 6 iterations
# acc: 0 contact cells, 1 sum gap, 2 sum gap^2, 3 sum r, 4 sum r t, 5 sum gap t, 6 sum t, 7 sum p (before
# the force scaling), 8 overlap cells, 9 sum |p - p_old|, 10 sum p
NCG_SC = wp.constant(8)
NCG_ACC = wp.constant(12)


@wp.kernel
def ncg_gap(
    c: wp.array3d(dtype=wp.vec2d),
    hs: wp.array3d(dtype=wp.float64),
    p: wp.array3d(dtype=wp.float64),
    sc: wp.array2d(dtype=wp.float64),
    force: int,
    g: wp.array3d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
):
    """Gap g = u + h (minus the approach when it is prescribed), u = Re(c) the product's
    field; sums over the contact (p > 0) of the cells and of g. One thread per strip."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    shift = wp.float64(0.0)
    if force == 0:
        shift = sc[k, 0]
    n_c = wp.float64(0.0)
    s_g = wp.float64(0.0)
    for i in range(p.shape[1]):
        gi = c[k, i, j][0] + hs[k, i, j] - shift
        g[k, i, j] = gi
        if p[k, i, j] > wp.float64(0.0):
            n_c = n_c + wp.float64(1.0)
            s_g = s_g + gi
    wp.atomic_add(acc, k, 0, n_c)
    wp.atomic_add(acc, k, 1, s_g)


@wp.kernel
def ncg_center(
    p: wp.array3d(dtype=wp.float64),
    sc: wp.array2d(dtype=wp.float64),
    force: int,
    g: wp.array3d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
):
    """Force mode: g -= mean of g on the contact (the unknown approach); sum of g^2 on the contact."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    gbar = wp.float64(0.0)
    if force != 0:
        gbar = acc[k, 1] / wp.max(acc[k, 0], wp.float64(1.0))
    s = wp.float64(0.0)
    for i in range(p.shape[1]):
        gi = g[k, i, j] - gbar
        g[k, i, j] = gi
        if p[k, i, j] > wp.float64(0.0):
            s = s + gi * gi
    wp.atomic_add(acc, k, 2, s)


@wp.kernel
def ncg_direction(
    p: wp.array3d(dtype=wp.float64),
    g: wp.array3d(dtype=wp.float64),
    sc: wp.array2d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
    t: wp.array3d(dtype=wp.float64),
):
    """Conjugate direction t = g + beta t on the contact (0 outside), beta = G_new/G_old
    where the previous step added no overlap cells (else 0)."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    beta = wp.float64(0.0)
    if sc[k, 3] != wp.float64(0.0):
        go = sc[k, 2]
        if go <= wp.float64(0.0):
            go = wp.float64(1.0)
        beta = acc[k, 2] / go
    for i in range(p.shape[1]):
        ti = wp.float64(0.0)
        if p[k, i, j] > wp.float64(0.0):
            ti = g[k, i, j] + beta * t[k, i, j]
        t[k, i, j] = ti


@wp.kernel
def ncg_step_sums(
    c: wp.array3d(dtype=wp.vec2d),
    p: wp.array3d(dtype=wp.float64),
    g: wp.array3d(dtype=wp.float64),
    t: wp.array3d(dtype=wp.float64),
    sc: wp.array2d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
):
    """Sums over the contact of r, r t, g t and t, r = Re(c) the product of t (the step length)."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    a3 = wp.float64(0.0)
    a4 = wp.float64(0.0)
    a5 = wp.float64(0.0)
    a6 = wp.float64(0.0)
    for i in range(p.shape[1]):
        if p[k, i, j] > wp.float64(0.0):
            r = c[k, i, j][0]
            ti = t[k, i, j]
            a3 = a3 + r
            a4 = a4 + r * ti
            a5 = a5 + g[k, i, j] * ti
            a6 = a6 + ti
    wp.atomic_add(acc, k, 3, a3)
    wp.atomic_add(acc, k, 4, a4)
    wp.atomic_add(acc, k, 5, a5)
    wp.atomic_add(acc, k, 6, a6)


@wp.func
def _ncg_tau(acc: wp.array2d(dtype=wp.float64), k: int, force: int):
    """Step length tau = sum(g t) / sum((r - rbar) t) on the contact (rbar = 0 with a prescribed approach)."""
    den = acc[k, 4]
    if force != 0:
        den = den - acc[k, 3] / wp.max(acc[k, 0], wp.float64(1.0)) * acc[k, 6]
    if den == wp.float64(0.0):
        den = wp.float64(1.0)
    return acc[k, 5] / den


@wp.kernel
def ncg_update(
    g: wp.array3d(dtype=wp.float64),
    t: wp.array3d(dtype=wp.float64),
    sc: wp.array2d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
    force: int,
    p: wp.array3d(dtype=wp.float64),
    pold: wp.array3d(dtype=wp.float64),
):
    """p -= tau t on the contact, projected on p >= 0; cells outside it that overlap (p = 0,
    g < 0) enter with -tau g. Sums of p and of the overlap cells."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    tau = _ncg_tau(acc, k, force)
    sp = wp.float64(0.0)
    nol = wp.float64(0.0)
    for i in range(p.shape[1]):
        pi = p[k, i, j]
        pold[k, i, j] = pi
        gi = g[k, i, j]
        if pi > wp.float64(0.0):
            pi = pi - tau * t[k, i, j]
        pi = wp.max(pi, wp.float64(0.0))
        if pi == wp.float64(0.0) and gi < wp.float64(0.0):
            nol = nol + wp.float64(1.0)
            pi = pi - tau * gi
        p[k, i, j] = pi
        sp = sp + pi
    wp.atomic_add(acc, k, 7, sp)
    wp.atomic_add(acc, k, 8, nol)


@wp.kernel
def ncg_scale(
    sc: wp.array2d(dtype=wp.float64),
    force: int,
    pold: wp.array3d(dtype=wp.float64),
    p: wp.array3d(dtype=wp.float64),
    acc: wp.array2d(dtype=wp.float64),
):
    """Force mode: p scaled to carry N; sums of |p - p_old| and of p."""
    k, j = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    f = wp.float64(1.0)
    if force != 0:
        f = sc[k, 0] / (acc[k, 7] * sc[k, 1])
    sd = wp.float64(0.0)
    sp = wp.float64(0.0)
    for i in range(p.shape[1]):
        pi = p[k, i, j] * f
        p[k, i, j] = pi
        sd = sd + wp.abs(pi - pold[k, i, j])
        sp = sp + pi
    wp.atomic_add(acc, k, 9, sd)
    wp.atomic_add(acc, k, 10, sp)


@wp.kernel
def ncg_finish(acc: wp.array2d(dtype=wp.float64), tol: wp.float64, sc: wp.array2d(dtype=wp.float64),
               n_active: wp.array(dtype=wp.int32)):
    """Per patch: eps = sum|p - p_old| / sum p, the iteration count, the CG memory (sum g^2,
    conjugate flag) and the stopping test; counts the patches still active."""
    k = wp.tid()
    if sc[k, 4] == wp.float64(0.0):
        return
    eps = acc[k, 9] / wp.max(acc[k, 10], wp.float64(1.0e-300))
    sc[k, 5] = eps
    sc[k, 6] = sc[k, 6] + wp.float64(1.0)
    sc[k, 2] = acc[k, 2]
    sc[k, 3] = wp.float64(0.0)
    if acc[k, 8] == wp.float64(0.0):
        sc[k, 3] = wp.float64(1.0)
    if eps > tol:
        wp.atomic_add(n_active, 0, 1)
    else:
        sc[k, 4] = wp.float64(0.0)


# ---------------------------------------------------------------------------
# the gap of two profiles placed in contact (railwear.contact.numerical.profile_gap)
# ---------------------------------------------------------------------------
@wp.kernel
def gap_curve(
    yt: wp.array(dtype=wp.float64),
    zt: wp.array(dtype=wp.float64),
    dyt: wp.array(dtype=wp.float64),
    dzt: wp.array(dtype=wp.float64),
    L: wp.float64,
    s0: wp.array(dtype=wp.float64),
    frame: wp.array2d(dtype=wp.float64),
    u: wp.array(dtype=wp.float64),
    tt: wp.array2d(dtype=wp.float64),
    nn: wp.array2d(dtype=wp.float64),
    ends: wp.array2d(dtype=wp.float64),
):
    """One profile's polyline at the arc lengths s0[k] + u in the frame (point, unit tangent)
    ``frame[k]`` of its contact point, made a graph over t: the run of increasing t through
    the middle sample, t clipped to the run's ends (ends[k] = (lo, hi)) and non-decreasing
    outside it; points beyond the profile's ends break the run. The same as ``_local`` and
    ``_graph`` of railwear.contact.numerical. One thread per contact."""
    k = wp.tid()
    m = u.shape[0]
    c = m // 2
    M = yt.shape[0]
    f = wp.float64(M - 1) / L
    py = frame[k, 0]
    pz = frame[k, 1]
    ty = frame[k, 2]
    tz = frame[k, 3]
    for j in range(m):
        s = s0[k] + u[j]
        q = wp.min(wp.max(s, wp.float64(0.0)), L) * f
        i = wp.min(int(q), M - 2)
        w = q - wp.float64(i)
        dy = yt[i] + w * dyt[i] - py
        dz = zt[i] + w * dzt[i] - pz
        tt[k, j] = dy * ty + dz * tz
        nn[k, j] = dz * ty - dy * tz
    # the breaks of the run: t not increasing, or a point beyond an end of the profile
    bhi = int(m - 1)
    j = int(c)
    while j < m - 1:
        sa = s0[k] + u[j]
        sb = s0[k] + u[j + 1]
        ok = tt[k, j + 1] > tt[k, j] and sa >= wp.float64(0.0) and sa <= L and sb >= wp.float64(0.0) and sb <= L
        if not ok:
            bhi = j
            j = m
        j = j + 1
    blo = int(0)
    j = int(c - 1)
    while j >= 0:
        sa = s0[k] + u[j]
        sb = s0[k] + u[j + 1]
        ok = tt[k, j + 1] > tt[k, j] and sa >= wp.float64(0.0) and sa <= L and sb >= wp.float64(0.0) and sb <= L
        if not ok:
            blo = j + 1
            j = -1
        j = j - 1
    lo = tt[k, blo]
    hi = tt[k, bhi]
    run = wp.float64(lo)
    for j in range(m):
        v = tt[k, j]
        if j < blo:
            v = lo
        elif j > bhi:
            v = hi
        else:
            v = wp.min(wp.max(v, lo), hi)
        run = wp.max(run, v)
        tt[k, j] = run
    ends[k, 0] = lo
    ends[k, 1] = hi


@wp.func
def _row_interp(x: wp.float64, t: wp.array2d(dtype=wp.float64), n: wp.array2d(dtype=wp.float64), k: int):
    """n(x) by linear interpolation in row k of the non-decreasing t (x inside the row's range)."""
    m = t.shape[1]
    a = int(0)
    b = int(m - 1)
    if x >= t[k, b]:
        return n[k, b]
    while b - a > 1:
        h = (a + b) // 2
        if t[k, h] <= x:
            a = h
        else:
            b = h
    return n[k, a] + (n[k, b] - n[k, a]) / (t[k, b] - t[k, a]) * (x - t[k, a])


@wp.kernel
def gap_query(
    tq: wp.array2d(dtype=wp.float64),
    tw: wp.array2d(dtype=wp.float64),
    nw: wp.array2d(dtype=wp.float64),
    ew: wp.array2d(dtype=wp.float64),
    tr: wp.array2d(dtype=wp.float64),
    nr: wp.array2d(dtype=wp.float64),
    er: wp.array2d(dtype=wp.float64),
    far: wp.float64,
    h: wp.array2d(dtype=wp.float64),
):
    """h = -(n_rail + n_wheel) at t = tq[k, j] from the two graphs; ``far`` outside the range
    where both curves are graphs."""
    k, j = wp.tid()
    x = tq[k, j]
    v = far
    if x >= wp.max(ew[k, 0], er[k, 0]) and x <= wp.min(ew[k, 1], er[k, 1]):
        v = -_row_interp(x, tr, nr, k) - _row_interp(x, tw, nw, k)
    h[k, j] = v
