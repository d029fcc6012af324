"""Warp kernels of the batched wheelset dynamics (one thread per trajectory).

The right-hand side is the one of :class:`railwear.wheelset.WheelsetModel`
(its scalar fast path ``_forces1`` and ``rhs``, written out in the docstring of
:mod:`railwear.wheelset`), term by term in the same order:

* bilinear interpolation of the contact-geometry table over (y, psi): the
  lateral cell by bisection of the (non-uniform) y grid, uniform in yaw; an
  invalid corner contributes no weight, a partially valid contact has its gap
  raised toward ``gap_big`` by the missing weight;
* normal-load sharing among the contacts of a wheel by a common vertical
  approach D (Newton from the right on the convex ``sum_c Q_c(D) = Q``);
* the creep law: Shen-Hedrick-Elkins in closed form (Kalker's coefficients
  interpolated linearly in log(a/b)), or the FASTSIM/exact ``CreepTable``
  (tensor-product cubic B-spline over (log a/b, t_x, t_y, t_phi) of its
  prefiltered, padded coefficients, 4^4 taps);
* suspension, the optional dead-band flange spring and the gyroscopic pair;
* in a steady curve (``curved != 0``; docs/theory/curving.md): the frame's yaw
  rate ``V kappa`` in the longitudinal and spin creepages, in the frame's power
  and in the gyroscopic pair, and the unbalanced lateral acceleration
  ``V^2 kappa cos(theta) - side g sin(theta)`` on the mass; per row
  ``cv[row] = (kappa, cos theta, side g sin theta)``. With ``curved == 0``
  none of these terms is evaluated (tangent results unchanged bit for bit).
* on an irregular track (``TrackData``; docs/theory/track.md, "The wheelset on the
  irregular track"): the track state ``tr = (y_t, y_t', y_t'', phi_t, phi_t')`` at the
  wheelset's position ``x = x0[row] + V t`` (``track_state``, the cubic-spline cells of
  the track on a uniform grid); the table is read at the position relative to the
  displaced rails (y - y_t, psi - y_t'), the lateral creepage takes the relative
  velocities (ydot - V y_t', psidot - V y_t''), the flange spring the relative
  offset; the track's roll adds its gravity component in the plane of the rails and
  the gyroscopic yaw moment of its roll rate ``V phi_t'``. The suspension holds to the
  design track. Without a track ``tr`` is zero: every term is then the tangent one to
  the bit (x - 0 = x).

``dopri5_advance`` integrates each trajectory with the Dormand-Prince 5(4)
pair (FSAL, per-trajectory step size and error control, Hairer's 4th-order
dense output at fixed output times) from its stored time to ``t_end`` (steps
are not clipped at ``t_end``, only at ``t_final``, so a run split into several
launches takes the same steps as one launch). The state carries two
quadratures besides (y, psi, ydot, psidot): the frame's work ``int P_drive dt``
and the dissipated creep energy ``int P_diss dt`` [J] (outside the error
control). ``wheelset_derivatives`` evaluates the right-hand side of a batch of
states (one launch per Runge-Kutta stage when the step loop runs on the host);
``wheelset_contacts`` writes the contact state of a batch of states.

Slot fields of the table ``sl[i, j, f, k]``: f = 0 gap, 1 rolling radius,
2 contact angle, 3 y_wheel, 4 s_wheel, 5 a1, 6 b1 (Hertz semi-axes at unit
load), 7 kh (Hertz constant), 8 s_rail (read only for the contact output, ``_slot_field``);
k = w K + c (wheel w, contact slot c). Scalar
parameters ``prm``: see ``P_*``. Per-thread scratch ``work[row, f, k]``:
the interpolated slot fields (f < 8), the weight sum (8), the vertical
share Q_c (9) and the Hertz constant of the vertical approach kh cos^2.5 (10). Launched by :mod:`railwear.wheelset.batch` and, for the two-axle bogie (the
section "bogie" at the end: ``bogie_rhs`` calls ``wheelset_rhs`` once per wheelset,
docs/theory/bogie.md), by :mod:`railwear.wheelset.bogie_batch`: the only modules that
import it.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

vec6d = wp.types.vector(length=6, dtype=wp.float64)
vec8d = wp.types.vector(length=8, dtype=wp.float64)

#: standard acceleration of gravity [m/s^2] (railwear.wheelset.GRAVITY)
GRAV = wp.constant(wp.float64(9.80665))

# scalar parameters (index into prm)
P_M = wp.constant(0)
P_IY = wp.constant(1)
P_IZ = wp.constant(2)
P_KLAT = wp.constant(3)
P_CY = wp.constant(4)
P_KYAW = wp.constant(5)
P_CPSI = wp.constant(6)
P_Q = wp.constant(7)
P_MU = wp.constant(8)
P_G = wp.constant(9)
P_FLANGE = wp.constant(10)
P_FDELTA = wp.constant(11)
P_FK0 = wp.constant(12)
P_GYRO = wp.constant(13)
P_R0 = wp.constant(14)
P_ETAPE = wp.constant(15)
P_GAPBIG = wp.constant(16)
P_KCL0 = wp.constant(17)
P_KCDL = wp.constant(18)
P_P0 = wp.constant(19)
P_DP = wp.constant(20)
P_PMAX = wp.constant(21)
N_PRM = 22

#: contact fields written by ``wheelset_contacts`` (out[row, k, f])
C_VALID = wp.constant(0)
C_XI = wp.constant(1)
C_ETA = wp.constant(2)
C_PHI = wp.constant(3)
C_N = wp.constant(4)
C_FX = wp.constant(5)
C_FY = wp.constant(6)
C_MZ = wp.constant(7)
C_S = wp.constant(8)
C_YW = wp.constant(9)
C_ANGLE = wp.constant(10)
C_RADIUS = wp.constant(11)
C_A = wp.constant(12)
C_B = wp.constant(13)
C_SR = wp.constant(14)
N_CONTACT_FIELDS = wp.constant(15)


@wp.struct
class WheelsetData:
    prm: wp.array(dtype=wp.float64)
    ygrid: wp.array(dtype=wp.float64)
    ws: wp.array3d(dtype=wp.float64)       # (ny, npsi, 4): roll, dz, roll_y, roll_psi
    sl: wp.array4d(dtype=wp.float64)       # (ny, npsi, 9, 2K)
    vb: wp.array3d(dtype=wp.float64)       # (ny, npsi, 2K) validity 0/1
    kc: wp.array2d(dtype=wp.float64)       # (4, n) Kalker C11, C22, C23, C33 on a uniform log(a/b) grid
    law: int                               # 0 SHE, 1 CreepTable
    ct_coef: wp.array2d(dtype=wp.float64)  # (m, 3) padded B-spline coefficients
    ct_strides: wp.array(dtype=int)        # (4,)
    ct_offsets: wp.array(dtype=int)        # (256,)
    ct_origin: wp.array(dtype=wp.float64)  # (4,)
    ct_step: wp.array(dtype=wp.float64)    # (4,)
    ct_upper: wp.array(dtype=wp.float64)   # (4,)
    kk_lr: wp.array(dtype=wp.float64)      # log(a/b) nodes of the CreepTable's Kalker table
    kk_c: wp.array2d(dtype=wp.float64)     # (3, n) C11, C22, C23 there
    cv: wp.array2d(dtype=wp.float64)       # (rows, 3) curve: kappa, cos(theta), side g sin(theta)
    curved: int                            # 0 tangent track (cv unused), 1 curves in cv
    work: wp.array3d(dtype=wp.float64)     # (rows, 11, 2K) scratch
    err: wp.array(dtype=int)               # (rows,) 1: a wheel without contact


@wp.struct
class TrackData:
    coef: wp.array3d(dtype=wp.float64)     # (n_tracks, n_cells, 8) cubic cells: alignment, cross-level angle
    idx: wp.array(dtype=int)               # (rows,) track of each row, -1: ideal track
    x0: wp.array(dtype=wp.float64)         # (rows,) position on the track at t = 0 [m]
    dx: wp.float64                         # grid step of the tracks [m]
    on: int                                # 0: no row has a track (coef, idx, x0 unused)


@wp.func
def track_state(T: TrackData, row: int, V: wp.float64, t: wp.float64):
    """(y_t, y_t', y_t'', phi_t, phi_t', 0) of row's track at x = x0[row] + V t (zero without a
    track): the cubic cell ((c0 u + c1) u + c2) u + c3 with u = x - i dx."""
    zero = wp.float64(0.0)
    if T.on == 0:
        return vec6d(zero, zero, zero, zero, zero, zero)
    k = T.idx[row]
    if k < 0:
        return vec6d(zero, zero, zero, zero, zero, zero)
    x = T.x0[row] + V * t
    n = T.coef.shape[1]
    i = wp.min(wp.max(int(wp.floor(x / T.dx)), 0), n - 1)
    u = x - T.dx * wp.float64(i)
    c0 = T.coef[k, i, 0]
    c1 = T.coef[k, i, 1]
    c2 = T.coef[k, i, 2]
    c3 = T.coef[k, i, 3]
    d0 = T.coef[k, i, 4]
    d1 = T.coef[k, i, 5]
    d2 = T.coef[k, i, 6]
    d3 = T.coef[k, i, 7]
    three = wp.float64(3.0)
    two = wp.float64(2.0)
    yt = ((c0 * u + c1) * u + c2) * u + c3
    yt1 = (three * c0 * u + two * c1) * u + c2
    yt2 = wp.float64(6.0) * c0 * u + two * c1
    ph = ((d0 * u + d1) * u + d2) * u + d3
    ph1 = (three * d0 * u + two * d1) * u + d2
    return vec6d(yt, yt1, yt2, ph, ph1, zero)


@wp.func
def _bisect_right(x: wp.array(dtype=wp.float64), v: wp.float64):
    # number of nodes <= v
    lo = int(0)
    hi = x.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if v < x[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@wp.func
def _bspline_w(t: wp.float64, tap: int):
    one = wp.float64(1.0)
    t2 = t * t
    t3 = t2 * t
    w = t3
    if tap == 0:
        w = (one - t) * (one - t) * (one - t)
    elif tap == 1:
        w = wp.float64(3.0) * t3 - wp.float64(6.0) * t2 + wp.float64(4.0)
    elif tap == 2:
        w = wp.float64(-3.0) * t3 + wp.float64(3.0) * t2 + wp.float64(3.0) * t + one
    return w / wp.float64(6.0)


@wp.func
def creep_table_forces(D: WheelsetData, a: wp.float64, b: wp.float64, N0: wp.float64,
                       xi: wp.float64, eta: wp.float64, phi: wp.float64):
    """(Fx, Fy, Mz) of the CreepTable (``CreepTable.forces`` with its cached Kalker table)."""
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    mu = D.prm[P_MU]
    G = D.prm[P_G]
    r = a / b
    lr = wp.log(r)
    # C11, C22, C23: linear interpolation on the (non-uniform) log(a/b) nodes
    nk = D.kk_lr.shape[0]
    x = wp.min(wp.max(lr, D.kk_lr[0]), D.kk_lr[nk - 1])
    i = wp.min(wp.max(_bisect_right(D.kk_lr, x) - 1, 0), nk - 2)
    x0 = D.kk_lr[i]
    dxk = D.kk_lr[i + 1] - x0
    c11 = D.kk_c[0, i] + (D.kk_c[0, i + 1] - D.kk_c[0, i]) / dxk * (x - x0)
    c22 = D.kk_c[1, i] + (D.kk_c[1, i + 1] - D.kk_c[1, i]) / dxk * (x - x0)
    c23 = D.kk_c[2, i] + (D.kk_c[2, i + 1] - D.kk_c[2, i]) / dxk * (x - x0)
    ab = a * b
    c = wp.sqrt(ab)
    lim = mu * N0
    if lim <= zero:
        return wp.vec3d(zero, zero, zero)
    g = G * ab / lim
    ux = xi * (g * c11)
    uy = eta * (g * c22)
    up = phi * (g * c * c23)
    p0 = (lr - D.ct_origin[0]) / D.ct_step[0]
    p1 = (ux / (one + wp.abs(ux)) - D.ct_origin[1]) / D.ct_step[1]
    p2 = (uy / (one + wp.abs(uy)) - D.ct_origin[2]) / D.ct_step[2]
    p3 = (up / (one + wp.abs(up)) - D.ct_origin[3]) / D.ct_step[3]
    p0 = wp.min(wp.max(p0, zero), D.ct_upper[0])
    p1 = wp.min(wp.max(p1, zero), D.ct_upper[1])
    p2 = wp.min(wp.max(p2, zero), D.ct_upper[2])
    p3 = wp.min(wp.max(p3, zero), D.ct_upper[3])
    i0 = int(wp.min(wp.floor(p0), D.ct_upper[0] - one))
    i1 = int(wp.min(wp.floor(p1), D.ct_upper[1] - one))
    i2 = int(wp.min(wp.floor(p2), D.ct_upper[2] - one))
    i3 = int(wp.min(wp.floor(p3), D.ct_upper[3] - one))
    t0 = p0 - wp.float64(i0)
    t1 = p1 - wp.float64(i1)
    t2 = p2 - wp.float64(i2)
    t3 = p3 - wp.float64(i3)
    base = D.ct_strides[0] * i0 + D.ct_strides[1] * i1 + D.ct_strides[2] * i2 + D.ct_strides[3] * i3
    fx = zero
    fy = zero
    mz = zero
    for tap in range(256):     # 4^4 taps (a dynamic loop: not unrolled, small code)
        k0 = tap // 64
        k1 = (tap // 16) % 4
        k2 = (tap // 4) % 4
        k3 = tap % 4
        w = _bspline_w(t0, k0) * _bspline_w(t1, k1) * _bspline_w(t2, k2) * _bspline_w(t3, k3)
        idx = base + D.ct_offsets[tap]
        fx = fx + w * D.ct_coef[idx, 0]
        fy = fy + w * D.ct_coef[idx, 1]
        mz = mz + w * D.ct_coef[idx, 2]
    return wp.vec3d(fx * lim, fy * lim, mz * lim * c)


@wp.func
def _slot_field(D: WheelsetData, i: int, j: int, w00: wp.float64, w01: wp.float64, w10: wp.float64,
                w11: wp.float64, f: int, k: int):
    """Slot field f of slot k at the table cell (i, j) with the bilinear weights w.. (invalid corners
    carry no weight), as the interpolation of ``wheelset_forces_track``."""
    v00 = w00 * D.vb[i, j, k]
    v01 = w01 * D.vb[i, j + 1, k]
    v10 = w10 * D.vb[i + 1, j, k]
    v11 = w11 * D.vb[i + 1, j + 1, k]
    den = (v00 + v11) + (v01 + v10)
    if den <= wp.float64(0.0):
        den = wp.float64(1.0)
    return ((v00 * D.sl[i, j, f, k] + v11 * D.sl[i + 1, j + 1, f, k])
            + (v01 * D.sl[i, j + 1, f, k] + v10 * D.sl[i + 1, j, f, k])) / den


@wp.func
def wheelset_forces(D: WheelsetData, y: wp.float64, psi: wp.float64, yd: wp.float64, pd: wp.float64,
                    V: wp.float64, row: int, write: int, out: wp.array3d(dtype=wp.float64)):
    """Generalised contact forces at one state on the ideal track: vec8 (Q_y, Q_psi, phi_y,
    phi_psi, P_drive, P_diss, roll, 0); sets D.err[row] = 1 when a wheel has no contact;
    with write = 1 the contact fields go to out[row, k, :]."""
    zero = wp.float64(0.0)
    return wheelset_forces_track(D, y, psi, yd, pd, V, row, write, out, vec6d(zero, zero, zero, zero, zero, zero))


@wp.func
def wheelset_forces_track(D: WheelsetData, y_abs: wp.float64, psi_abs: wp.float64, yd_abs: wp.float64,
                          pd: wp.float64, V: wp.float64, row: int, write: int, out: wp.array3d(dtype=wp.float64),
                          tr: vec6d):
    """``wheelset_forces`` on the track of state ``tr`` (``track_state``): the contacts at the
    position relative to the displaced rails. The roll (and phi_y, phi_psi) are relative to
    the track; P_drive makes P_diss = P_drive - (ydot Q_y,creep + psidot Q_psi,creep) hold
    with the absolute velocities."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    prm = D.prm
    y = y_abs - tr[0]               # relative to the displaced rails
    psi = psi_abs - tr[1]
    yd = yd_abs - V * tr[1]
    pdr = pd - V * tr[2]
    S = D.sl.shape[3]
    K = S // 2
    ny = D.ygrid.shape[0]
    npsi = D.ws.shape[1]
    # --- table cell (as _Table.interp1: mirror-exact weights and corner pairs)
    yc = wp.min(wp.max(y, D.ygrid[0]), D.ygrid[ny - 1])
    i = wp.min(wp.max(_bisect_right(D.ygrid, yc) - 1, 0), ny - 2)
    dyc = D.ygrid[i + 1] - D.ygrid[i]
    ulo = (D.ygrid[i + 1] - yc) / dyc
    uhi = (yc - D.ygrid[i]) / dyc
    pc = wp.float64(0.5) * (prm[P_P0] + prm[P_PMAX])
    u = (wp.min(wp.max(psi, prm[P_P0]), prm[P_PMAX]) - pc) / prm[P_DP]
    j = int(0)
    vlo = one
    vhi = zero
    if npsi % 2 == 1:
        hm = (npsi - 1) // 2
        fl = wp.min(wp.max(wp.floor(u), wp.float64(-hm)), wp.float64(hm - 1))
        j = int(fl) + hm
        vlo = (fl + one) - u
        vhi = u - fl
    else:
        v = u + wp.float64(0.5) * wp.float64(npsi - 1)
        j = wp.min(int(wp.floor(v)), npsi - 2)
        vhi = v - wp.float64(j)
        vlo = one - vhi
    w00 = ulo * vlo
    w01 = ulo * vhi
    w10 = uhi * vlo
    w11 = uhi * vhi
    roll = (w00 * D.ws[i, j, 0] + w11 * D.ws[i + 1, j + 1, 0]) + (w01 * D.ws[i, j + 1, 0] + w10 * D.ws[i + 1, j, 0])
    roll_y = (w00 * D.ws[i, j, 2] + w11 * D.ws[i + 1, j + 1, 2]) + (w01 * D.ws[i, j + 1, 2] + w10 * D.ws[i + 1, j, 2])
    roll_p = (w00 * D.ws[i, j, 3] + w11 * D.ws[i + 1, j + 1, 3]) + (w01 * D.ws[i, j + 1, 3] + w10 * D.ws[i + 1, j, 3])
    gap_big = prm[P_GAPBIG]
    for k in range(S):
        if D.vb[i, j, k] + D.vb[i, j + 1, k] + D.vb[i + 1, j, k] + D.vb[i + 1, j + 1, k] <= zero:
            # no corner of the cell has this contact: inactive (wsum 0), its fields unused; as the
            # interpolation below gives it (the same bits wherever they are read)
            for f in range(8):
                D.work[row, f, k] = zero
            D.work[row, 0, k] = gap_big
            D.work[row, 8, k] = zero
            D.work[row, 9, k] = zero
            D.work[row, 10, k] = zero
            continue
        v00 = w00 * D.vb[i, j, k]
        v01 = w01 * D.vb[i, j + 1, k]
        v10 = w10 * D.vb[i + 1, j, k]
        v11 = w11 * D.vb[i + 1, j + 1, k]
        wsum = (v00 + v11) + (v01 + v10)
        den = one
        if wsum > zero:
            den = wsum
        for f in range(8):
            val = ((v00 * D.sl[i, j, f, k] + v11 * D.sl[i + 1, j + 1, f, k])
                   + (v01 * D.sl[i, j + 1, f, k] + v10 * D.sl[i + 1, j, f, k])) / den
            D.work[row, f, k] = val
        D.work[row, 0, k] = D.work[row, 0, k] + (one - wsum) * gap_big
        D.work[row, 8, k] = wsum
        D.work[row, 9, k] = zero
        D.work[row, 10, k] = D.work[row, 7, k] * wp.pow(wp.cos(D.work[row, 2, k]), wp.float64(2.5))
    # --- load sharing per wheel (common approach D, Newton from the right)
    Q = prm[P_Q]
    thr = wp.float64(1e-12)
    tiny = wp.float64(1e-300)
    for w in range(2):
        nact = int(0)
        k0 = int(-1)
        gmin = zero
        for c in range(K):
            k = w * K + c
            if D.work[row, 8, k] > thr:
                nact = nact + 1
                if k0 < 0 or D.work[row, 0, k] < gmin:
                    k0 = k
                    gmin = D.work[row, 0, k]
        if nact == 0:
            D.err[row] = 1
        elif nact == 1:
            D.work[row, 9, k0] = Q
        else:
            c0 = D.work[row, 10, k0]
            Dap = gmin + wp.pow(Q / wp.max(c0, tiny), wp.float64(2.0) / wp.float64(3.0))
            for it in range(50):
                fval = -Q
                df = zero
                for c in range(K):
                    k = w * K + c
                    if D.work[row, 8, k] > thr:
                        pen = Dap - D.work[row, 0, k]
                        if pen > zero:
                            ce = D.work[row, 10, k]
                            sq = wp.sqrt(pen)
                            fval = fval + ce * pen * sq
                            df = df + wp.float64(1.5) * ce * sq
                step = fval / wp.max(df, tiny)
                Dap = Dap - step
                if wp.abs(step) < wp.float64(1e-14):
                    break
            for c in range(K):
                k = w * K + c
                if D.work[row, 8, k] > thr:
                    pen = Dap - D.work[row, 0, k]
                    if pen > zero:
                        D.work[row, 9, k] = D.work[row, 10, k] * wp.pow(pen, wp.float64(1.5))
    # --- creepages, creep forces, generalised forces, powers
    Om = V / prm[P_R0]
    pdz = pd                    # absolute yaw rate (creepages xi, phi): pd + V kappa in a curve
    if D.curved != 0:
        pdz = pd + V * D.cv[row, 0]
    M_creep = zero
    et = prm[P_ETAPE]
    G = prm[P_G]
    mu = prm[P_MU]
    l0 = prm[P_KCL0]
    dl = prm[P_KCDL]
    nkc = D.kc.shape[1] - 1
    Qy = zero
    Qp = zero
    P_diss = zero
    F_pull = zero
    T_axle = zero
    Qy_creep = zero
    X_psi = zero
    lw = vec8d(zero, zero, zero, zero, zero, zero, zero, zero)   # the left wheel's sums
    for k in range(S):
        if k == K:   # sum each wheel on its own, then left + right: exactly odd under the mirror
            lw = vec8d(Qy, Qp, P_diss, F_pull, T_axle, Qy_creep, X_psi, M_creep)
            Qy = zero
            Qp = zero
            P_diss = zero
            F_pull = zero
            T_axle = zero
            Qy_creep = zero
            X_psi = zero
            M_creep = zero
        qc = D.work[row, 9, k]
        loaded = int(0)
        if D.work[row, 8, k] > thr and qc > wp.float64(1e-9) * Q:
            loaded = 1
        if write != 0:
            for f in range(N_CONTACT_FIELDS):
                out[row, k, f] = zero
        if loaded == 1:
            s = -one
            if k >= K:
                s = one
            ang = D.work[row, 2, k]
            cd = wp.cos(ang)
            sn = wp.sin(ang)
            r = D.work[row, 1, k]
            N0 = qc / cd
            l = s * (et + D.work[row, 3, k])
            xi = (V - Om * r - l * pdz) / V
            eta = (yd - r * (roll_y * yd + roll_p * pdr) - Om * r * psi) / (V * cd)
            sp = (pdz * cd - s * Om * sn) / V
            n13 = wp.pow(N0, one / wp.float64(3.0))
            a = D.work[row, 5, k] * n13
            b = D.work[row, 6, k] * n13
            Fx = zero
            Fy = zero
            Mz = zero
            if D.law == 0:
                u = (wp.log(a / b) - l0) / dl
                i0 = wp.min(wp.max(int(u), 0), nkc - 1)
                t = wp.min(wp.max(u - wp.float64(i0), zero), one)
                c11 = D.kc[0, i0] + t * (D.kc[0, i0 + 1] - D.kc[0, i0])
                c22 = D.kc[1, i0] + t * (D.kc[1, i0 + 1] - D.kc[1, i0])
                c23 = D.kc[2, i0] + t * (D.kc[2, i0 + 1] - D.kc[2, i0])
                c33 = D.kc[3, i0] + t * (D.kc[3, i0 + 1] - D.kc[3, i0])
                c2 = a * b
                cc = wp.sqrt(c2)
                Fx = -G * c2 * c11 * xi
                Fy = -G * c2 * (c22 * eta + cc * c23 * sp)
                Mz = G * c2 * cc * (c23 * eta - cc * c33 * sp)
                F = wp.sqrt(Fx * Fx + Fy * Fy)
                zz = F / (mu * N0)
                fac = one / zz
                if zz < wp.float64(3.0):
                    fac = one - zz / wp.float64(3.0) + zz * zz / wp.float64(27.0)
                Fx = Fx * fac
                Fy = Fy * fac
                Mz = Mz * fac
            else:
                fr = creep_table_forces(D, a, b, N0, xi, eta, sp)
                Fx = fr[0]
                Fy = fr[1]
                Mz = fr[2]
            Qy = Qy + (Fy * (one - r * roll_y) / cd - s * qc * sn / cd)
            Qp = Qp + (-l * Fx + Mz * cd - Fy * r * roll_p / cd)
            Qy_creep = Qy_creep + Fy * (one - r * roll_y) / cd
            X_psi = X_psi + Fy * r * roll_p / cd
            P_diss = P_diss - V * (Fx * xi + Fy * eta + Mz * sp)
            F_pull = F_pull - Fx
            T_axle = T_axle + (r * Fx + psi * r * Fy / cd + s * Mz * sn)
            M_creep = M_creep + (-l * Fx + Mz * cd)
            if write != 0:
                out[row, k, C_VALID] = one
                out[row, k, C_XI] = xi
                out[row, k, C_ETA] = eta
                out[row, k, C_PHI] = sp
                out[row, k, C_N] = (qc - s * Fy * sn) / cd
                out[row, k, C_FX] = Fx
                out[row, k, C_FY] = Fy
                out[row, k, C_MZ] = Mz
                out[row, k, C_S] = D.work[row, 4, k]
                out[row, k, C_YW] = D.work[row, 3, k]
                out[row, k, C_SR] = _slot_field(D, i, j, w00, w01, w10, w11, 8, k)
                out[row, k, C_ANGLE] = ang
                out[row, k, C_RADIUS] = r
                out[row, k, C_A] = a
                out[row, k, C_B] = b
    Qy = lw[0] + Qy
    Qp = lw[1] + Qp
    P_diss = lw[2] + P_diss
    F_pull = lw[3] + F_pull
    T_axle = lw[4] + T_axle
    Qy_creep = lw[5] + Qy_creep
    X_psi = lw[6] + X_psi
    M_creep = lw[7] + M_creep
    P_drive = V * F_pull + Om * T_axle
    if D.curved != 0:
        P_drive = P_drive - V * D.cv[row, 0] * M_creep
    P_drive = P_drive + V * (tr[1] * Qy_creep - tr[2] * X_psi)    # zero on the ideal track
    return vec8d(Qy, Qp, roll_y, roll_p, P_drive, P_diss, roll, zero)


@wp.func
def wheelset_rhs(D: WheelsetData, q: vec6d, V: wp.float64, row: int, dummy: wp.array3d(dtype=wp.float64)):
    """d/dt of (y, psi, ydot, psidot, W_drive, W_diss) (WheelsetModel.rhs plus the two powers)
    on the ideal track."""
    zero = wp.float64(0.0)
    return wheelset_rhs_track(D, q, V, row, dummy, vec6d(zero, zero, zero, zero, zero, zero))


@wp.func
def wheelset_rhs_track(D: WheelsetData, q: vec6d, V: wp.float64, row: int, dummy: wp.array3d(dtype=wp.float64),
                       tr: vec6d):
    """``wheelset_rhs`` on the track of state ``tr`` (``track_state``; zero: the ideal track)."""
    prm = D.prm
    one = wp.float64(1.0)
    y = q[0]
    psi = q[1]
    yd = q[2]
    pd = q[3]
    g = wheelset_forces_track(D, y, psi, yd, pd, V, row, 0, dummy, tr)
    Fy = g[0] - prm[P_KLAT] * y - prm[P_CY] * yd
    pdz = pd
    # the track's roll phi_t: the gravity component in the plane of the rails rolled by
    # sigma theta + phi_t, minus the curve's (zero for phi_t = 0)
    cph = wp.cos(tr[3]) - one
    sph = wp.sin(tr[3])
    if D.curved != 0:
        pdz = pd + V * D.cv[row, 0]
        Fy = Fy - prm[P_M] * (V * V * D.cv[row, 0] * D.cv[row, 1] - D.cv[row, 2])
        Fy = Fy - prm[P_M] * (V * V * D.cv[row, 0] * (D.cv[row, 1] * cph - D.cv[row, 2] * sph / GRAV)
                              - D.cv[row, 2] * cph - GRAV * D.cv[row, 1] * sph)
    else:  # m (g sin phi_t): the curved branch's value for a tangent row (kappa = 0, theta = 0) to the bit
        Fy = Fy + prm[P_M] * (GRAV * sph)
    if prm[P_FLANGE] != wp.float64(0.0):
        yr = y - tr[0]
        over = wp.abs(yr) - prm[P_FDELTA]
        if over > wp.float64(0.0):
            sgn = wp.float64(1.0)
            if yr < wp.float64(0.0):
                sgn = wp.float64(-1.0)
            Fy = Fy - prm[P_FK0] * over * sgn
    M = g[1] - prm[P_KYAW] * psi - prm[P_CPSI] * pd
    if prm[P_GYRO] != wp.float64(0.0):
        IO = prm[P_IY] * (V / prm[P_R0])
        gy = IO * g[2]
        Fy = Fy - gy * pdz
        M = M + gy * (yd - V * tr[1]) + IO * V * tr[4]
    return vec6d(yd, pd, Fy / prm[P_M], M / prm[P_IZ], g[4], g[5])


@wp.kernel
def wheelset_derivatives(D: WheelsetData, T: TrackData, q: wp.array2d(dtype=wp.float64),
                         V: wp.array(dtype=wp.float64), dummy: wp.array3d(dtype=wp.float64),
                         dq: wp.array2d(dtype=wp.float64)):
    # on a track, row tid lies at x = T.x0[tid]
    tid = wp.tid()
    s = vec6d(q[tid, 0], q[tid, 1], q[tid, 2], q[tid, 3], wp.float64(0.0), wp.float64(0.0))
    f = wheelset_rhs_track(D, s, V[tid], tid, dummy, track_state(T, tid, V[tid], wp.float64(0.0)))
    for c in range(6):
        dq[tid, c] = f[c]


@wp.kernel
def wheelset_contacts(D: WheelsetData, T: TrackData, q: wp.array2d(dtype=wp.float64),
                      V: wp.array(dtype=wp.float64), out: wp.array3d(dtype=wp.float64),
                      glob: wp.array2d(dtype=wp.float64)):
    # glob[row]: roll, P_diss, P_drive, Q_y, Q_psi; on a track, row tid lies at x = T.x0[tid]
    tid = wp.tid()
    g = wheelset_forces_track(D, q[tid, 0], q[tid, 1], q[tid, 2], q[tid, 3], V[tid], tid, 1, out,
                              track_state(T, tid, V[tid], wp.float64(0.0)))
    glob[tid, 0] = g[6]
    glob[tid, 1] = g[5]
    glob[tid, 2] = g[4]
    glob[tid, 3] = g[0]
    glob[tid, 4] = g[1]


# Dormand-Prince 5(4) (Hairer, Norsett, Wanner, Solving ODEs I, Table 5.2; dense output of DOPRI5)
C2 = wp.constant(wp.float64(1.0 / 5.0))
C3 = wp.constant(wp.float64(3.0 / 10.0))
C4 = wp.constant(wp.float64(4.0 / 5.0))
C5 = wp.constant(wp.float64(8.0 / 9.0))
A21 = wp.constant(wp.float64(1.0 / 5.0))
A31 = wp.constant(wp.float64(3.0 / 40.0))
A32 = wp.constant(wp.float64(9.0 / 40.0))
A41 = wp.constant(wp.float64(44.0 / 45.0))
A42 = wp.constant(wp.float64(-56.0 / 15.0))
A43 = wp.constant(wp.float64(32.0 / 9.0))
A51 = wp.constant(wp.float64(19372.0 / 6561.0))
A52 = wp.constant(wp.float64(-25360.0 / 2187.0))
A53 = wp.constant(wp.float64(64448.0 / 6561.0))
A54 = wp.constant(wp.float64(-212.0 / 729.0))
A61 = wp.constant(wp.float64(9017.0 / 3168.0))
A62 = wp.constant(wp.float64(-355.0 / 33.0))
A63 = wp.constant(wp.float64(46732.0 / 5247.0))
A64 = wp.constant(wp.float64(49.0 / 176.0))
A65 = wp.constant(wp.float64(-5103.0 / 18656.0))
B1 = wp.constant(wp.float64(35.0 / 384.0))
B3 = wp.constant(wp.float64(500.0 / 1113.0))
B4 = wp.constant(wp.float64(125.0 / 192.0))
B5 = wp.constant(wp.float64(-2187.0 / 6784.0))
B6 = wp.constant(wp.float64(11.0 / 84.0))
E1 = wp.constant(wp.float64(71.0 / 57600.0))
E3 = wp.constant(wp.float64(-71.0 / 16695.0))
E4 = wp.constant(wp.float64(71.0 / 1920.0))
E5 = wp.constant(wp.float64(-17253.0 / 339200.0))
E6 = wp.constant(wp.float64(22.0 / 525.0))
E7 = wp.constant(wp.float64(-1.0 / 40.0))
D1 = wp.constant(wp.float64(-12715105075.0 / 11282082432.0))
D3 = wp.constant(wp.float64(87487479700.0 / 32700410799.0))
D4 = wp.constant(wp.float64(-10690763975.0 / 1880347072.0))
D5 = wp.constant(wp.float64(701980252875.0 / 199316789632.0))
D6 = wp.constant(wp.float64(-1453857185.0 / 822651844.0))
D7 = wp.constant(wp.float64(69997945.0 / 29380423.0))


@wp.func
def _accepted_factor(err: wp.float64, rejected: int):
    """The step controller after an accepted step (the wheelset's and the bogie's pair): the new
    step over the old, 0.9 err^(-1/5) within [0.2, 10], at most 1 right after a rejection."""
    fac = wp.float64(10.0)
    if err > wp.float64(0.0):
        fac = wp.min(wp.float64(10.0), wp.float64(0.9) * wp.pow(err, wp.float64(-0.2)))
    if rejected != 0:
        fac = wp.min(fac, wp.float64(1.0))
    return wp.max(fac, wp.float64(0.2))


@wp.func
def _rejected_factor(err: wp.float64):
    """The step controller after a rejected step: 0.9 err^(-1/5), at least 0.2 (0.2 for a NaN error)."""
    if err != err:
        return wp.float64(0.2)
    return wp.max(wp.float64(0.2), wp.float64(0.9) * wp.pow(err, wp.float64(-0.2)))


@wp.func
def _err_norm(e: vec6d, y0: vec6d, y1: vec6d, rtol: wp.float64, atol: wp.array(dtype=wp.float64)):
    acc = wp.float64(0.0)
    for c in range(4):
        sc = atol[c] + rtol * wp.max(wp.abs(y0[c]), wp.abs(y1[c]))
        z = e[c] / sc
        acc = acc + z * z
    return wp.sqrt(acc / wp.float64(4.0))


@wp.kernel
def dopri5_advance(D: WheelsetData, T: TrackData, V: wp.array(dtype=wp.float64), t_arr: wp.array(dtype=wp.float64),
                   h_arr: wp.array(dtype=wp.float64), q_arr: wp.array2d(dtype=wp.float64),
                   f_arr: wp.array2d(dtype=wp.float64), kout_arr: wp.array(dtype=int),
                   status: wp.array(dtype=int), counts: wp.array2d(dtype=int),
                   t_end: wp.float64, t_final: wp.float64, out_t: wp.array(dtype=wp.float64),
                   out_q: wp.array3d(dtype=wp.float64), rtol: wp.float64, atol: wp.array(dtype=wp.float64),
                   max_step: wp.float64, h_min: wp.float64, max_steps: int, y_max: wp.float64,
                   psi_max: wp.float64, dummy: wp.array3d(dtype=wp.float64)):
    # status: 0 running/finished, 1 left the table, 2 step size too small, 3 too many steps,
    # 4 a wheel without contact, 5 non-finite state
    tid = wp.tid()
    if status[tid] != 0:
        return
    Vt = V[tid]
    t = t_arr[tid]
    h = h_arr[tid]
    y0 = vec6d(q_arr[tid, 0], q_arr[tid, 1], q_arr[tid, 2], q_arr[tid, 3], q_arr[tid, 4], q_arr[tid, 5])
    k1 = vec6d(f_arr[tid, 0], f_arr[tid, 1], f_arr[tid, 2], f_arr[tid, 3], f_arr[tid, 4], f_arr[tid, 5])
    kout = kout_arr[tid]
    n_out = out_t.shape[0]
    nacc = counts[tid, 0]
    nrej = counts[tid, 1]
    nfev = counts[tid, 2]
    st = int(0)
    rejected = int(0)
    one = wp.float64(1.0)
    while t < t_end and st == 0 and t < t_final:
        if nacc + nrej >= max_steps:
            st = 3
            break
        hh = wp.min(h, max_step)
        last = int(0)
        if t + hh >= t_final:
            hh = t_final - t
            last = 1
        t_new = t + hh
        if last == 1:
            t_new = t_final
        k2 = wheelset_rhs_track(D, y0 + hh * (A21 * k1), Vt, tid, dummy, track_state(T, tid, Vt, t + C2 * hh))
        k3 = wheelset_rhs_track(D, y0 + hh * (A31 * k1 + A32 * k2), Vt, tid, dummy,
                                track_state(T, tid, Vt, t + C3 * hh))
        k4 = wheelset_rhs_track(D, y0 + hh * (A41 * k1 + A42 * k2 + A43 * k3), Vt, tid, dummy,
                                track_state(T, tid, Vt, t + C4 * hh))
        k5 = wheelset_rhs_track(D, y0 + hh * (A51 * k1 + A52 * k2 + A53 * k3 + A54 * k4), Vt, tid, dummy,
                                track_state(T, tid, Vt, t + C5 * hh))
        tr1 = track_state(T, tid, Vt, t_new)
        k6 = wheelset_rhs_track(D, y0 + hh * (A61 * k1 + A62 * k2 + A63 * k3 + A64 * k4 + A65 * k5), Vt, tid,
                                dummy, tr1)
        y1 = y0 + hh * (B1 * k1 + B3 * k3 + B4 * k4 + B5 * k5 + B6 * k6)
        k7 = wheelset_rhs_track(D, y1, Vt, tid, dummy, tr1)
        nfev = nfev + 6
        if D.err[tid] != 0:
            st = 4
            break
        e = hh * (E1 * k1 + E3 * k3 + E4 * k4 + E5 * k5 + E6 * k6 + E7 * k7)
        err = _err_norm(e, y0, y1, rtol, atol)
        if err <= one:
            # accepted: dense output at the output times in (t, t + hh]
            ydiff = y1 - y0
            bspl = hh * k1 - ydiff
            r4 = ydiff - hh * k7 - bspl
            r5 = hh * (D1 * k1 + D3 * k3 + D4 * k4 + D5 * k5 + D6 * k6 + D7 * k7)
            while kout < n_out:
                to = out_t[kout]
                if to > t_new:
                    break
                th = (to - t) / hh
                th1 = one - th
                yo = y0 + th * (ydiff + th1 * (bspl + th * (r4 + th1 * r5)))
                if to == t_new:
                    yo = y1
                for c in range(6):
                    out_q[tid, kout, c] = yo[c]
                kout = kout + 1
            t = t_new
            y0 = y1
            k1 = k7
            nacc = nacc + 1
            h = hh * _accepted_factor(err, rejected)
            rejected = 0
            if wp.abs(y1[0] - tr1[0]) > y_max or wp.abs(y1[1] - tr1[1]) > psi_max:
                st = 1
        else:
            nrej = nrej + 1
            h = hh * _rejected_factor(err)
            rejected = 1
            if h < h_min:
                st = 2
    t_arr[tid] = t
    h_arr[tid] = h
    for c in range(6):
        q_arr[tid, c] = y0[c]
        f_arr[tid, c] = k1[c]
    kout_arr[tid] = kout
    counts[tid, 0] = nacc
    counts[tid, 1] = nrej
    counts[tid, 2] = nfev
    status[tid] = st


# --- bogie ---------------------------------------------------------------------------------------------------
# Two wheelsets in a bogie frame (railwear.wheelset.bogie, docs/theory/bogie.md), one thread per bogie.
# Each wheelset is evaluated by ``wheelset_rhs`` above on the data of a suspension-free copy of the wheelset
# model (its contact, curve, gyroscopic and flange terms), in the scratch row 2 tid + w of that data (w = 0
# leading, 1 trailing; the rows' curves cv[2 tid + w] are the trajectory's); this section adds the primary
# suspension to the moving frame, the frame's equations and the secondary suspension to the car body that
# follows the track. State (14): per wheelset (y, psi, ydot, psidot), the frame's, then the frame's work and
# the dissipated creep energy of both wheelsets [J]. Bogie parameters ``bp``: see ``B_*``. On an irregular
# track (``TrackData`` with two rows per bogie, as the wheelset data: row 2 tid + w at x = x0[2 tid + w] + V t,
# the leading wheelset 2 b ahead of the trailing one) each wheelset's contact is that of ``wheelset_rhs_track``
# at its own position; the suspensions hold to the design track (docs/theory/bogie.md).

vec14d = wp.types.vector(length=14, dtype=wp.float64)

B_HALF = wp.constant(0)     # half wheelbase b [m]
B_KPY = wp.constant(1)      # primary lateral stiffness per wheelset [N/m]
B_CPY = wp.constant(2)      # primary lateral damping per wheelset [N s/m]
B_KPP = wp.constant(3)      # primary yaw stiffness per wheelset [N m/rad]
B_CPP = wp.constant(4)      # primary yaw damping per wheelset [N m s/rad]
B_KSY = wp.constant(5)      # secondary lateral stiffness [N/m]
B_CSY = wp.constant(6)      # secondary lateral damping [N s/m]
B_KSP = wp.constant(7)      # secondary yaw stiffness [N m/rad]
B_CSP = wp.constant(8)      # secondary yaw damping [N m s/rad]
B_MLAT = wp.constant(9)     # mass whose unbalanced lateral force loads the frame (frame + car body share) [kg]
B_MF = wp.constant(10)      # frame mass [kg]
B_IF = wp.constant(11)      # frame yaw inertia [kg m^2]
N_BPRM = 12


@wp.func
def bogie_rhs(D: WheelsetData, bp: wp.array(dtype=wp.float64), q: vec14d, V: wp.float64, tid: int,
              dummy: wp.array3d(dtype=wp.float64), T: TrackData, t: wp.float64):
    """d/dt of the bogie state (BogieModel.rhs plus the two powers of both wheelsets) at time t (the
    wheelsets' track positions; zero track states without a track)."""
    zero = wp.float64(0.0)
    b = bp[B_HALF]
    hb2 = wp.float64(0.5) * b * b
    kap = zero
    a_y = zero
    if D.curved != 0:
        kap = D.cv[2 * tid, 0]
        a_y = V * V * kap * D.cv[2 * tid, 1] - D.cv[2 * tid, 2]
    yf = q[8]
    pf = q[9]
    ydf = q[10]
    pdf = q[11]
    m = D.prm[P_M]
    Iz = D.prm[P_IZ]
    f0 = wheelset_rhs_track(D, vec6d(q[0], q[1], q[2], q[3], zero, zero), V, 2 * tid, dummy,
                            track_state(T, 2 * tid, V, t))
    f1 = wheelset_rhs_track(D, vec6d(q[4], q[5], q[6], q[7], zero, zero), V, 2 * tid + 1, dummy,
                            track_state(T, 2 * tid + 1, V, t))
    F0 = -(bp[B_KPY] * (q[0] + kap * hb2 - yf - b * pf) + bp[B_CPY] * (q[2] - ydf - b * pdf))
    M0 = -(bp[B_KPP] * (q[1] + kap * b - pf) + bp[B_CPP] * (q[3] - pdf))
    F1 = -(bp[B_KPY] * (q[4] + kap * hb2 - yf + b * pf) + bp[B_CPY] * (q[6] - ydf + b * pdf))
    M1 = -(bp[B_KPP] * (q[5] - kap * b - pf) + bp[B_CPP] * (q[7] - pdf))
    Ff = -F0 - F1 - (bp[B_KSY] * yf + bp[B_CSY] * ydf) - bp[B_MLAT] * a_y
    Mf = -(b * F0 + M0) - (-b * F1 + M1) - (bp[B_KSP] * pf + bp[B_CSP] * pdf)
    return vec14d(q[2], q[3], f0[2] + F0 / m, f0[3] + M0 / Iz,
                  q[6], q[7], f1[2] + F1 / m, f1[3] + M1 / Iz,
                  ydf, pdf, Ff / bp[B_MF], Mf / bp[B_IF], f0[4] + f1[4], f0[5] + f1[5])


@wp.func
def _row14(a: wp.array2d(dtype=wp.float64), i: int):
    return vec14d(a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5], a[i, 6], a[i, 7], a[i, 8], a[i, 9],
                  a[i, 10], a[i, 11], a[i, 12], a[i, 13])


@wp.kernel
def bogie_derivatives(D: WheelsetData, bp: wp.array(dtype=wp.float64), T: TrackData,
                      q: wp.array2d(dtype=wp.float64), V: wp.array(dtype=wp.float64),
                      dummy: wp.array3d(dtype=wp.float64), dq: wp.array2d(dtype=wp.float64)):
    # on a track, the wheelsets of bogie tid lie at x = T.x0[2 tid + w]
    tid = wp.tid()
    zero = wp.float64(0.0)
    s = vec14d(q[tid, 0], q[tid, 1], q[tid, 2], q[tid, 3], q[tid, 4], q[tid, 5], q[tid, 6], q[tid, 7],
               q[tid, 8], q[tid, 9], q[tid, 10], q[tid, 11], zero, zero)
    f = bogie_rhs(D, bp, s, V[tid], tid, dummy, T, zero)
    for c in range(14):
        dq[tid, c] = f[c]


@wp.func
def _bogie_err_norm(e: vec14d, y0: vec14d, y1: vec14d, rtol: wp.float64, atol: wp.array(dtype=wp.float64)):
    acc = wp.float64(0.0)
    for c in range(12):
        sc = atol[c] + rtol * wp.max(wp.abs(y0[c]), wp.abs(y1[c]))
        z = e[c] / sc
        acc = acc + z * z
    return wp.sqrt(acc / wp.float64(12.0))


@wp.kernel
def bogie_dopri5_advance(D: WheelsetData, bp: wp.array(dtype=wp.float64), T: TrackData,
                         V: wp.array(dtype=wp.float64),
                         t_arr: wp.array(dtype=wp.float64), h_arr: wp.array(dtype=wp.float64),
                         q_arr: wp.array2d(dtype=wp.float64), f_arr: wp.array2d(dtype=wp.float64),
                         kout_arr: wp.array(dtype=int), status: wp.array(dtype=int), counts: wp.array2d(dtype=int),
                         t_end: wp.float64, t_final: wp.float64, out_t: wp.array(dtype=wp.float64),
                         out_q: wp.array3d(dtype=wp.float64), rtol: wp.float64, atol: wp.array(dtype=wp.float64),
                         max_step: wp.float64, h_min: wp.float64, max_steps: int, y_max: wp.float64,
                         psi_max: wp.float64, dummy: wp.array3d(dtype=wp.float64)):
    # dopri5_advance for the bogie: the same pair, step control and dense output; status 1 when a
    # wheelset leaves the table, 4 when a wheel of either wheelset has no contact
    tid = wp.tid()
    if status[tid] != 0:
        return
    Vt = V[tid]
    t = t_arr[tid]
    h = h_arr[tid]
    y0 = _row14(q_arr, tid)
    k1 = _row14(f_arr, tid)
    kout = kout_arr[tid]
    n_out = out_t.shape[0]
    nacc = counts[tid, 0]
    nrej = counts[tid, 1]
    nfev = counts[tid, 2]
    st = int(0)
    rejected = int(0)
    one = wp.float64(1.0)
    while t < t_end and st == 0 and t < t_final:
        if nacc + nrej >= max_steps:
            st = 3
            break
        hh = wp.min(h, max_step)
        last = int(0)
        if t + hh >= t_final:
            hh = t_final - t
            last = 1
        t_new = t + hh
        if last == 1:
            t_new = t_final
        k2 = bogie_rhs(D, bp, y0 + hh * (A21 * k1), Vt, tid, dummy, T, t + C2 * hh)
        k3 = bogie_rhs(D, bp, y0 + hh * (A31 * k1 + A32 * k2), Vt, tid, dummy, T, t + C3 * hh)
        k4 = bogie_rhs(D, bp, y0 + hh * (A41 * k1 + A42 * k2 + A43 * k3), Vt, tid, dummy, T, t + C4 * hh)
        k5 = bogie_rhs(D, bp, y0 + hh * (A51 * k1 + A52 * k2 + A53 * k3 + A54 * k4), Vt, tid, dummy, T,
                       t + C5 * hh)
        k6 = bogie_rhs(D, bp, y0 + hh * (A61 * k1 + A62 * k2 + A63 * k3 + A64 * k4 + A65 * k5), Vt, tid, dummy, T,
                       t_new)
        y1 = y0 + hh * (B1 * k1 + B3 * k3 + B4 * k4 + B5 * k5 + B6 * k6)
        k7 = bogie_rhs(D, bp, y1, Vt, tid, dummy, T, t_new)
        nfev = nfev + 6
        if D.err[2 * tid] != 0 or D.err[2 * tid + 1] != 0:
            st = 4
            break
        e = hh * (E1 * k1 + E3 * k3 + E4 * k4 + E5 * k5 + E6 * k6 + E7 * k7)
        err = _bogie_err_norm(e, y0, y1, rtol, atol)
        if err <= one:
            ydiff = y1 - y0
            bspl = hh * k1 - ydiff
            r4 = ydiff - hh * k7 - bspl
            r5 = hh * (D1 * k1 + D3 * k3 + D4 * k4 + D5 * k5 + D6 * k6 + D7 * k7)
            while kout < n_out:
                to = out_t[kout]
                if to > t_new:
                    break
                th = (to - t) / hh
                th1 = one - th
                yo = y0 + th * (ydiff + th1 * (bspl + th * (r4 + th1 * r5)))
                if to == t_new:
                    yo = y1
                for c in range(14):
                    out_q[tid, kout, c] = yo[c]
                kout = kout + 1
            t = t_new
            y0 = y1
            k1 = k7
            nacc = nacc + 1
            h = hh * _accepted_factor(err, rejected)
            rejected = 0
            # the table is left where a wheelset's position relative to its displaced rails leaves it
            tr0 = track_state(T, 2 * tid, Vt, t_new)
            tr1 = track_state(T, 2 * tid + 1, Vt, t_new)
            if wp.max(wp.abs(y1[0] - tr0[0]), wp.abs(y1[4] - tr1[0])) > y_max:
                st = 1
            if wp.max(wp.abs(y1[1] - tr0[1]), wp.abs(y1[5] - tr1[1])) > psi_max:
                st = 1
        else:
            nrej = nrej + 1
            h = hh * _rejected_factor(err)
            rejected = 1
            if h < h_min:
                st = 2
    t_arr[tid] = t
    h_arr[tid] = h
    for c in range(14):
        q_arr[tid, c] = y0[c]
        f_arr[tid, c] = k1[c]
    kout_arr[tid] = kout
    counts[tid, 0] = nacc
    counts[tid, 1] = nrej
    counts[tid, 2] = nfev
    status[tid] = st
