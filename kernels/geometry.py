"""Warp kernels of the wheel-rail contact geometry (distance function).

Every kernel works in the frame of a RIGHT wheel: each side's wheel and rail
profile is given in the right-hand frame and the left pair is mirrored into
place, so the left wheel of a wheelset at (y, psi, phi) is evaluated as a right
wheel at (-y, -psi, -phi) on the left side's tables (index ``cw = 2 * case + w``,
``w = 0`` left, ``w = 1`` right, ``sgn = -1, +1``). The profile tables of the
two sides are stacked in one :class:`Sides` struct, row ``w`` per side (a
side's arrays are padded to the longer one; ``w_n``, ``r_n`` give each side's
length).

Frames (track, right-handed): x forward, y to the right, z down. A wheel
station (one point of the wheel profile) is a circle of radius ``R`` about the
axle, at lateral body coordinate ``eta``. With lateral shift ``ty``, yaw
``psi`` (about +z) and roll ``phi`` (about +x, positive lowers the right
wheel), the point at angle ``theta`` of that circle (``theta = 0`` the lowest
point of the unyawed, unrolled wheel) lies at (axle centre at height
``-r0``, i.e. vertical shift 0)::

    X = R sin(theta) cos(psi) - (eta cos(phi) - R cos(theta) sin(phi)) sin(psi)
    Y = ty + R sin(theta) sin(psi) + (eta cos(phi) - R cos(theta) sin(phi)) cos(psi)
    Z = -r0 + eta sin(phi) + R cos(theta) cos(phi)

The rail is a prism along x with surface ``Zr(Y)`` (a C1 cubic Hermite
interpolant on a uniform lateral grid). The distance function of a station
is the smallest vertical gap between its circle and the rail,
``g = min_theta [Zr(Y(theta)) - Z(theta)]``, found by Newton's method on
``dg/dtheta = 0`` from the circle's lowest point ``theta = 0`` (where
``d2g/dtheta2 <= 0`` the step goes to the closed-form lowest point of the
circle tilted by the local rail slope ``m``: ``tan(theta) = -a / b``,
``a = m sin(psi)``, ``b = m sin(phi) cos(psi) + cos(phi)``). Without yaw the
first step is already converged. The angle is carried as (sin, cos) and
rotated by each Newton step.

Launched by ``railwear/geometry/engine.py`` (the only importer of this
module); ``railwear/geometry/reference.py`` is the same computation in numpy.
The method: ``docs/theory/geometry.md``.
"""

import warp as wp

BIG = wp.constant(wp.float64(1.0e3))  # gap [m] of a station with no rail below it


@wp.struct
class Sides:
    """The prepared profile tables of both sides, row w = 0 left, 1 right (right-hand frame)."""
    w_n: wp.array(dtype=int)                 # (2,) wheel grid stations of each side
    w_h: wp.array(dtype=wp.float64)          # (2,) arc-length step of each wheel grid [m]
    w_e: wp.array(dtype=wp.float64)          # (2,) body lateral coordinate of each tape circle [m]
    eta: wp.array2d(dtype=wp.float64)        # (2, ns) station body lateral coordinate [m]
    wy: wp.array2d(dtype=wp.float64)         # (2, ns) station lateral coordinate on the profile [m]
    wz: wp.array2d(dtype=wp.float64)         # (2, ns) station radius increase [m]
    wty: wp.array2d(dtype=wp.float64)        # (2, ns) unit tangent, y
    wtz: wp.array2d(dtype=wp.float64)        # (2, ns) unit tangent, z
    w_curv: wp.array2d(dtype=wp.float64)     # (2, ns) profile curvature [1/m]
    r_n: wp.array(dtype=int)                 # (2,) rail table nodes of each side
    r_y0: wp.array(dtype=wp.float64)         # (2,) first rail node [m]
    hr: wp.float64                           # rail node spacing [m] (both sides)
    rz: wp.array2d(dtype=wp.float64)         # (2, nr) rail height (track z, down) [m]
    rm: wp.array2d(dtype=wp.float64)         # (2, nr) rail slope dz/dY
    r_s: wp.array2d(dtype=wp.float64)        # (2, nr) rail arc length [m]
    r_dsdY: wp.array2d(dtype=wp.float64)
    r_yp: wp.array2d(dtype=wp.float64)       # (2, nr) lateral coordinate on the rail profile [m]
    r_dydY: wp.array2d(dtype=wp.float64)
    r_curv: wp.array2d(dtype=wp.float64)     # (2, nr) rail profile curvature [1/m]


@wp.func
def _cell(u: wp.float64, n: int):
    """Cell k in [0, n-2] of a uniform grid of n points holding the grid coordinate u,
    and the local coordinate t = u - k."""
    k = int(wp.floor(u))
    if k < 0:
        k = 0
    if k > n - 2:
        k = n - 2
    return k, u - wp.float64(k)


@wp.func
def _hermite_basis(t: wp.float64):
    """Cubic Hermite basis (h00, h10, h01, h11) at t in [0, 1]."""
    one = wp.float64(1.0)
    t2 = t * t
    h00 = (one + wp.float64(2.0) * t) * (one - t) * (one - t)
    h10 = t * (one - t) * (one - t)
    h01 = t2 * (wp.float64(3.0) - wp.float64(2.0) * t)
    h11 = t2 * (t - one)
    return h00, h10, h01, h11


@wp.func
def _hermite_dbasis(t: wp.float64):
    """t-derivatives (d00, d10, d11) of the cubic Hermite basis (d01 = -d00)."""
    t2 = t * t
    d00 = wp.float64(6.0) * (t2 - t)
    d10 = wp.float64(3.0) * t2 - wp.float64(4.0) * t + wp.float64(1.0)
    d11 = wp.float64(3.0) * t2 - wp.float64(2.0) * t
    return d00, d10, d11


@wp.func
def _wheel_pose(sgn: wp.float64, ty: wp.float64, psi: wp.float64, phi: wp.float64):
    """Pose of wheel sgn (-1 left, +1 right) evaluated as a right wheel: the mirrored
    lateral shift and the sines and cosines of the mirrored yaw and roll."""
    ps = sgn * psi
    ph = sgn * phi
    return sgn * ty, wp.sin(ps), wp.cos(ps), wp.sin(ph), wp.cos(ph)


@wp.func
def _wheel_sign(cw: int):
    """Case c and side sign (-1 left, +1 right) of the wheel index cw = 2 c + w."""
    c = cw // 2
    return c, wp.float64(2 * (cw - 2 * c) - 1)


@wp.func
def rail_eval(Y: wp.float64, T: Sides, w: int):
    """Cubic Hermite rail height Zr(Y) [m, down] of side w, slope dZr/dY and second
    derivative on its uniform grid. Returns (Zr, m, m2, inside); inside = 0 (and
    Zr = BIG) when Y lies outside the rail."""
    n = T.r_n[w]
    hr = T.hr
    u = (Y - T.r_y0[w]) / hr
    if u < wp.float64(0.0) or u > wp.float64(n - 1):
        return BIG, wp.float64(0.0), wp.float64(0.0), 0
    k, t = _cell(u, n)
    z0 = T.rz[w, k]
    z1 = T.rz[w, k + 1]
    m0 = T.rm[w, k] * hr
    m1 = T.rm[w, k + 1] * hr
    h00, h10, h01, h11 = _hermite_basis(t)
    z = h00 * z0 + h10 * m0 + h01 * z1 + h11 * m1
    d00, d10, d11 = _hermite_dbasis(t)
    m = (d00 * (z0 - z1) + d10 * m0 + d11 * m1) / hr
    e00 = wp.float64(12.0) * t - wp.float64(6.0)
    e10 = wp.float64(6.0) * t - wp.float64(4.0)
    e11 = wp.float64(6.0) * t - wp.float64(2.0)
    m2 = (e00 * (z0 - z1) + e10 * m0 + e11 * m1) / (hr * hr)
    return z, m, m2, 1


@wp.func
def station_gap(ty: wp.float64, sps: wp.float64, cps: wp.float64, sph: wp.float64, cph: wp.float64,
                eta: wp.float64, dr: wp.float64, r0: wp.float64, T: Sides, w: int):
    """Smallest vertical gap of one wheel station (radius r0 + dr) to the rail of side w.

    Newton iteration on theta for d(gap)/d(theta) = 0 from the lowest point
    theta = 0 (the closed-form tilted-circle point where the second derivative
    is not positive). Returns (gap, sin(theta), Y, m, inside)."""
    R = r0 + dr
    st = wp.float64(0.0)
    ct = wp.float64(1.0)
    for _it in range(16):
        Y = ty + R * st * sps + (eta * cph - R * ct * sph) * cps
        zr, m, m2, ins = rail_eval(Y, T, w)
        d1Y = R * (ct * sps + st * sph * cps)
        d2Y = R * (ct * sph * cps - st * sps)
        g1 = m * d1Y + R * st * cph
        g2 = m2 * d1Y * d1Y + m * d2Y + R * ct * cph
        dth = wp.float64(0.0)
        if g2 > wp.float64(0.0):
            dth = -g1 / g2
        else:
            a = m * sps
            b = wp.max(m * sph * cps + cph, wp.float64(1.0e-3))
            dth = wp.atan2(-a, b) - wp.atan2(st, ct)
        dth = wp.clamp(dth, wp.float64(-0.05), wp.float64(0.05))
        if wp.abs(dth) < wp.float64(1.0e-14):
            break
        sd = wp.sin(dth)
        cd = wp.cos(dth)
        st_new = st * cd + ct * sd
        ct = ct * cd - st * sd
        st = st_new
    Y = ty + R * st * sps + (eta * cph - R * ct * sph) * cps
    zr, m, m2, inside = rail_eval(Y, T, w)
    # Z + r0 written without cancellation: 1 - ct cph = (1 - ct) + ct (1 - cph)
    omc = st * st / (wp.float64(1.0) + ct) + ct * (wp.float64(1.0) - cph)
    zw = eta * sph + dr * ct * cph - r0 * omc
    return zr - zw, st, Y, m, inside


@wp.func
def dgap_dphi(sps: wp.float64, cps: wp.float64, sph: wp.float64, cph: wp.float64,
              eta: wp.float64, R: wp.float64, st: wp.float64, m: wp.float64):
    """Derivative of a station's gap with respect to the roll (envelope theorem)."""
    ct = wp.sqrt(wp.max(wp.float64(1.0) - st * st, wp.float64(0.0)))
    dY = (-eta * sph - R * ct * cph) * cps
    dZ = eta * cph - R * ct * sph
    return m * dY - dZ


@wp.kernel
def gap_grid(ty: wp.array(dtype=wp.float64), psi: wp.array(dtype=wp.float64),
             phi: wp.array(dtype=wp.float64), T: Sides, r0: wp.float64, full: int,
             gap: wp.array2d(dtype=wp.float64), ycon: wp.array2d(dtype=wp.float64),
             scon: wp.array2d(dtype=wp.float64), offset: int):
    """Distance function over the whole wheel grid: gap[i, cw] (and, when full = 1,
    the lateral position Y and sin(theta) of each station's closest point). Rows
    beyond the side's own grid hold BIG (and 0). Thread (j, cw) does station
    i = j + offset (a launch may cover a contiguous part of the stations)."""
    j, cw = wp.tid()
    i = j + offset
    c, sgn = _wheel_sign(cw)
    w = cw - 2 * c
    if i >= T.w_n[w]:
        gap[i, cw] = BIG
        if full == 1:
            ycon[i, cw] = wp.float64(0.0)
            scon[i, cw] = wp.float64(0.0)
        return
    t, sps, cps, sph, cph = _wheel_pose(sgn, ty[c], psi[c], phi[c])
    g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, T.eta[w, i], T.wz[w, i], r0, T, w)
    gap[i, cw] = g
    if full == 1:
        ycon[i, cw] = Y
        scon[i, cw] = st


@wp.kernel
def chunk_min(ty: wp.array(dtype=wp.float64), psi: wp.array(dtype=wp.float64),
              phi: wp.array(dtype=wp.float64), T: Sides, r0: wp.float64, chunk: int,
              done: wp.array(dtype=wp.int32), pmin: wp.array2d(dtype=wp.float64),
              parg: wp.array2d(dtype=wp.int32), offset: int):
    """Smallest gap and its station over one chunk of the wheel grid (first reduction step).
    Thread (j, ch) does wheel cw = j + offset (a launch may cover a contiguous part of the wheels).
    Cases whose roll iteration has converged (done = 1, roll no longer changed) keep the values
    of the previous launch, which are those this one would write."""
    j, ch = wp.tid()
    cw = j + offset
    c, sgn = _wheel_sign(cw)
    if done[c] == 1:
        return
    w = cw - 2 * c
    t, sps, cps, sph, cph = _wheel_pose(sgn, ty[c], psi[c], phi[c])
    ns = T.w_n[w]
    i0 = ch * chunk
    i1 = wp.min(i0 + chunk, ns)
    best = wp.float64(1.0e30)
    arg = wp.min(i0, ns - 1)
    for i in range(i0, i1):
        g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, T.eta[w, i], T.wz[w, i], r0, T, w)
        if g < best:
            best = g
            arg = i
    pmin[cw, ch] = best
    parg[cw, ch] = arg


@wp.kernel
def roll_update(ty: wp.array(dtype=wp.float64), psi: wp.array(dtype=wp.float64), T: Sides, r0: wp.float64,
                pmin: wp.array2d(dtype=wp.float64), parg: wp.array2d(dtype=wp.int32),
                solve_roll: int, tol: wp.float64,
                phi: wp.array(dtype=wp.float64), lo: wp.array(dtype=wp.float64),
                hi: wp.array(dtype=wp.float64), done: wp.array(dtype=wp.int32),
                gmin: wp.array2d(dtype=wp.float64), amin: wp.array2d(dtype=wp.int32),
                fres: wp.array(dtype=wp.float64), n_open: wp.array(dtype=wp.int32)):
    """Second reduction step and one safeguarded Newton step of the roll constraint.

    F(phi) = gmin_right - gmin_left (both wheels touch when F = 0); F decreases
    with phi. The bracket [lo, hi] is narrowed with the sign of F; a Newton step
    (dF/dphi from the envelope theorem at the two closest stations) that leaves
    the bracket is replaced by bisection. Converged cases (|F| <= tol) are frozen.
    Every step is odd under the mirror (left and right swapped, y, psi, phi -> -y,
    -psi, -phi), so mirrored cases iterate to exactly opposite rolls.
    """
    c = wp.tid()
    nch = pmin.shape[1]
    ph_c = phi[c]
    F = wp.float64(0.0)
    dF = wp.float64(0.0)
    for w in range(2):
        cw = 2 * c + w
        best = wp.float64(1.0e30)
        arg = int(0)
        for k in range(nch):
            if pmin[cw, k] < best:
                best = pmin[cw, k]
                arg = parg[cw, k]
        gmin[c, w] = best
        amin[c, w] = arg
        sgn = wp.float64(2 * w - 1)
        t, sps, cps, sph, cph = _wheel_pose(sgn, ty[c], psi[c], ph_c)
        g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, T.eta[w, arg], T.wz[w, arg], r0, T, w)
        d = sgn * dgap_dphi(sps, cps, sph, cph, T.eta[w, arg], r0 + T.wz[w, arg], st, m)
        F = F + sgn * best
        dF = dF + sgn * d
    fres[c] = F
    if solve_roll == 0 or done[c] == 1:
        return
    if wp.abs(F) <= tol or hi[c] - lo[c] < wp.float64(1.0e-15):
        done[c] = 1
        return
    if F > wp.float64(0.0):
        lo[c] = ph_c
    else:
        hi[c] = ph_c
    nxt = wp.float64(0.5) * (lo[c] + hi[c])
    if dF < wp.float64(0.0):
        cand = ph_c - F / dF
        if cand > lo[c] and cand < hi[c]:
            nxt = cand
    phi[c] = nxt
    wp.atomic_add(n_open, 0, 1)


@wp.func
def wheel_point(s: wp.float64, T: Sides, w: int):
    """Wheel profile point of side w and its s-derivative at arc length s (cubic Hermite
    of the grid points and unit tangents, uniform spacing T.w_h[w])."""
    h = T.w_h[w]
    j, t = _cell(s / h, T.w_n[w])
    one = wp.float64(1.0)
    h00, b10, h01, b11 = _hermite_basis(t)
    h10 = b10 * h
    h11 = b11 * h
    b00, d10, d11 = _hermite_dbasis(t)
    d00 = b00 / h
    y = h00 * T.wy[w, j] + h10 * T.wty[w, j] + (one - h00) * T.wy[w, j + 1] + h11 * T.wty[w, j + 1]
    z = h00 * T.wz[w, j] + h10 * T.wtz[w, j] + (one - h00) * T.wz[w, j + 1] + h11 * T.wtz[w, j + 1]
    dy = d00 * (T.wy[w, j] - T.wy[w, j + 1]) + d10 * T.wty[w, j] + d11 * T.wty[w, j + 1]
    dz = d00 * (T.wz[w, j] - T.wz[w, j + 1]) + d10 * T.wtz[w, j] + d11 * T.wtz[w, j + 1]
    return y, z, dy, dz


@wp.func
def dgap_ds(s: wp.float64, ty: wp.float64, sps: wp.float64, cps: wp.float64,
            sph: wp.float64, cph: wp.float64, r0: wp.float64, T: Sides, w: int):
    """d(gap)/ds along the wheel profile of side w (envelope theorem over theta)."""
    y, z, dy, dz = wheel_point(s, T, w)
    g, st, Y, m, inside = station_gap(ty, sps, cps, sph, cph, T.w_e[w] + y, z, r0, T, w)
    ct = wp.sqrt(wp.max(wp.float64(1.0) - st * st, wp.float64(0.0)))
    dYs = dz * st * sps + (dy * cph - dz * ct * sph) * cps
    dZs = dy * sph + dz * ct * cph
    return m * dYs - dZs


@wp.kernel
def refine(ty: wp.array(dtype=wp.float64), psi: wp.array(dtype=wp.float64),
           phi: wp.array(dtype=wp.float64), idx: wp.array2d(dtype=wp.int32),
           T: Sides, r0: wp.float64, out: wp.array3d(dtype=wp.float64)):
    """Sub-grid contact point near grid station idx[cw, k] (-1 = empty slot).

    Solves d(gap)/ds = 0 on the cubic Hermite wheel profile within one grid
    step on either side of the station (Illinois regula falsi); writes
    out[cw, k, :] = (gap, s, y_wheel, dr, sin(theta), Y, m, dgap/dphi, inside).
    """
    cw, k = wp.tid()
    i = idx[cw, k]
    if i < 0:
        for q in range(9):
            out[cw, k, q] = wp.float64(0.0)
        return
    c, sgn = _wheel_sign(cw)
    w = cw - 2 * c
    t, sps, cps, sph, cph = _wheel_pose(sgn, ty[c], psi[c], phi[c])
    ns = T.w_n[w]
    h = T.w_h[w]
    smax = h * wp.float64(ns - 1)
    si = h * wp.float64(i)
    a = wp.max(si - h, wp.float64(0.0))
    b = wp.min(si + h, smax)
    fa = dgap_ds(a, t, sps, cps, sph, cph, r0, T, w)
    fb = dgap_ds(b, t, sps, cps, sph, cph, r0, T, w)
    s = si
    if fa < wp.float64(0.0) and fb > wp.float64(0.0):
        side = int(0)
        for _it in range(60):
            s = (a * fb - b * fa) / (fb - fa)
            fs = dgap_ds(s, t, sps, cps, sph, cph, r0, T, w)
            if fs == wp.float64(0.0) or b - a < wp.float64(1.0e-14):
                break
            if fs < wp.float64(0.0):
                a = s
                fa = fs
                if side == -1:
                    fb = fb * wp.float64(0.5)
                side = -1
            else:
                b = s
                fb = fs
                if side == 1:
                    fa = fa * wp.float64(0.5)
                side = 1
    y, z, dy, dz = wheel_point(s, T, w)
    yt = T.w_e[w]
    g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, yt + y, z, r0, T, w)
    d = sgn * dgap_dphi(sps, cps, sph, cph, yt + y, r0 + z, st, m)
    out[cw, k, 0] = g
    out[cw, k, 1] = s
    out[cw, k, 2] = y
    out[cw, k, 3] = z
    out[cw, k, 4] = st
    out[cw, k, 5] = Y
    out[cw, k, 6] = m
    out[cw, k, 7] = d
    out[cw, k, 8] = wp.float64(inside)


@wp.kernel
def roll_correct(out: wp.array3d(dtype=wp.float64), phi: wp.array(dtype=wp.float64)):
    """Newton correction of the roll with the sub-grid (refined) closest points."""
    c = wp.tid()
    F = out[2 * c + 1, 0, 0] - out[2 * c, 0, 0]
    dF = out[2 * c + 1, 0, 7] - out[2 * c, 0, 7]
    if dF < wp.float64(0.0):
        step = -F / dF
        lim = wp.float64(1.0e-4)
        phi[c] = phi[c] + wp.clamp(step, -lim, lim)


@wp.func
def _insert_lowest(cand: wp.array2d(dtype=wp.int32), gap: wp.array2d(dtype=wp.float64), cw: int, i: int):
    """Put station i into the list cand[cw, :] of the lowest gaps (-1 = free)."""
    cap = cand.shape[1]
    slot = int(-1)
    worst = wp.float64(-1.0e30)
    for k in range(cap):
        ik = cand[cw, k]
        if ik < 0:
            slot = k
            break
        if gap[ik, cw] > worst:
            worst = gap[ik, cw]
            slot = k
    if cand[cw, slot] < 0 or gap[i, cw] < worst:
        cand[cw, slot] = i


@wp.kernel
def find_minima(gap: wp.array2d(dtype=wp.float64), w_n: wp.array(dtype=int), thresh: wp.float64,
                prominence: wp.float64, cand: wp.array2d(dtype=wp.int32), offset: int):
    """Local minima of the distance function of one wheel (column cw of gap, over the
    w_n[w] stations of its side's grid).

    Candidates are the grid points with gap[i-1] >= gap[i] < gap[i+1] and
    gap[i] <= min + thresh, in station order c_1 < c_2 < ... Two neighbouring
    candidates whose separating maximum rises less than ``prominence`` above
    the higher of them form one minimum: the higher one is dropped (the right
    one when equal). Writes up to cand.shape[1] station indices with the
    lowest gaps (-1 = none). Thread j does wheel cw = j + offset (a launch may cover a
    contiguous part of the wheels).
    """
    cw = wp.tid() + offset
    ns = w_n[cw % 2]
    cap = cand.shape[1]
    for k in range(cap):
        cand[cw, k] = -1
    gmin = wp.float64(1.0e30)
    for i in range(ns):
        gmin = wp.min(gmin, gap[i, cw])
    lim = gmin + thresh
    prev = int(-1)
    pval = wp.float64(0.0)
    pdrop = int(0)
    run_max = wp.float64(-1.0e30)
    for i in range(1, ns - 1):
        gi = gap[i, cw]
        run_max = wp.max(run_max, gi)
        if gi <= gap[i - 1, cw] and gi < gap[i + 1, cw] and gi <= lim:
            ndrop = int(0)
            if prev >= 0:
                shallow = run_max - wp.max(pval, gi) < prominence
                if shallow and gi < pval:
                    pdrop = 1
                if shallow and pval <= gi:
                    ndrop = 1
                if pdrop == 0:
                    _insert_lowest(cand, gap, cw, prev)
            prev = i
            pval = gi
            pdrop = ndrop
            run_max = gi
    if prev >= 0 and pdrop == 0:
        _insert_lowest(cand, gap, cw, prev)


@wp.func
def _hermite_u(x: wp.float64, x0: wp.float64, h: wp.float64, n: int, f: wp.array2d(dtype=wp.float64),
               df: wp.array2d(dtype=wp.float64), w: int):
    """Cubic Hermite interpolation on a uniform grid of n nodes, row w (clamped to the grid)."""
    k, t = _cell(wp.clamp((x - x0) / h, wp.float64(0.0), wp.float64(n - 1)), n)
    one = wp.float64(1.0)
    h00, h10, h01, h11 = _hermite_basis(t)
    return h00 * f[w, k] + (one - h00) * f[w, k + 1] + h * (h10 * df[w, k] + h11 * df[w, k + 1])


@wp.func
def _linear_u(x: wp.float64, x0: wp.float64, h: wp.float64, n: int, f: wp.array2d(dtype=wp.float64), w: int):
    """Linear interpolation on a uniform grid of n nodes, row w (clamped to the grid)."""
    k, t = _cell(wp.clamp((x - x0) / h, wp.float64(0.0), wp.float64(n - 1)), n)
    return f[w, k] + t * (f[w, k + 1] - f[w, k])


@wp.kernel
def assemble(cand: wp.array2d(dtype=wp.int32), out: wp.array3d(dtype=wp.float64), separation: wp.float64,
             r0: wp.float64, T: Sides,
             res: wp.array3d(dtype=wp.float64), valid: wp.array2d(dtype=wp.int32),
             chk: wp.array2d(dtype=wp.float64)):
    """Contact slots of one wheel: the refined candidates sorted by gap (stable),
    the first K written as res[field, cw, k] with the fields
    (gap above the wheel's smallest, y_wheel, s_wheel, y_rail, s_rail,
    x_contact, radius, angle, curv_wheel_lat, curv_wheel_roll, curv_rail_lat,
    y_track, z_track); chk[cw] = (candidates, candidates off the rail, smallest gap)."""
    cw = wp.tid()
    ncand = cand.shape[1]
    K = res.shape[2]
    w = cw % 2
    sgn = wp.float64(2 * w - 1)
    y0 = T.r_y0[w]
    hr = T.hr
    nr = T.r_n[w]
    big = wp.float64(1.0e300)
    nc = int(0)
    nbad = int(0)
    gbest = big
    for j in range(ncand):
        if cand[cw, j] >= 0:
            nc += 1
            if out[cw, j, 8] < wp.float64(0.5):
                nbad += 1
            gbest = wp.min(gbest, out[cw, j, 0])
    chk[cw, 0] = wp.float64(nc)
    chk[cw, 1] = wp.float64(nbad)
    chk[cw, 2] = gbest
    last_g = -big
    last_j = int(-1)
    for k in range(K):
        # next candidate in (gap, index) order after (last_g, last_j)
        sel = int(-1)
        sel_g = big
        for j in range(ncand):
            if cand[cw, j] >= 0:
                gj = out[cw, j, 0]
                after = gj > last_g or (gj == last_g and j > last_j)
                if after and (gj < sel_g or (gj == sel_g and j < sel)):
                    sel = j
                    sel_g = gj
        ok = int(0)
        if sel >= 0:
            if sel_g - gbest <= separation + wp.float64(1.0e-15):
                ok = 1
            last_g = sel_g
            last_j = sel
        valid[cw, k] = ok
        if ok == 0:
            for f in range(13):
                res[f, cw, k] = wp.float64(0.0)
        else:
            s_w = out[cw, sel, 1]
            radius = r0 + out[cw, sel, 3]
            st = out[cw, sel, 4]
            Y = out[cw, sel, 5]
            m = out[cw, sel, 6]
            angle = wp.atan(-m)
            zr, mm, m2, ins = rail_eval(Y, T, w)
            res[0, cw, k] = sel_g - gbest
            res[1, cw, k] = out[cw, sel, 2]
            res[2, cw, k] = s_w
            res[3, cw, k] = _hermite_u(Y, y0, hr, nr, T.r_yp, T.r_dydY, w)
            res[4, cw, k] = _hermite_u(Y, y0, hr, nr, T.r_s, T.r_dsdY, w)
            res[5, cw, k] = radius * st
            res[6, cw, k] = radius
            res[7, cw, k] = angle
            res[8, cw, k] = _linear_u(s_w, wp.float64(0.0), T.w_h[w], T.w_n[w], T.w_curv, w)
            res[9, cw, k] = wp.cos(angle) / radius
            res[10, cw, k] = _linear_u(Y, y0, hr, nr, T.r_curv, w)
            res[11, cw, k] = sgn * Y
            res[12, cw, k] = zr
