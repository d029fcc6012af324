"""Warp kernels of the frictional-power mapping onto the wheel profile.

``strips_to_profile``: one thread per (patch, strip). The strip's power per
unit lateral length P [W/m] (either given, or integrated here along x from
the power density field) is spread over the lateral interval of the strip
cell, mapped to the profile arc length ``s = s_contact + scale * y`` (scale = 1
when the patch's lateral axis lies along the profile tangent), and added to
the bins of a fixed arc-length grid in proportion to the overlap, so the
integral is conserved. The bins are [edges[k], edges[k+1]] (binary search);
parts beyond the first/last edge go to the first/last bin (``_add_to_bins``).

``fastsim_wear_strips``: the same mapping fused with FASTSIM on Hertz patches
(one thread per (patch, strip)): the strip is marched by FASTSIM's own cell
function (``railwear.kernels.fastsim.fastsim_cell``) over the unit template
scaled by the patch's semi-axes, its power (and, with a wear law, the law's
depth rate cell by cell, ``cell_wear``) integrated along x and added straight
to the profile bins, with no per-cell field or strip array stored.
On CUDA the adds are atomic; on the CPU a launch runs serially.
Launched by :mod:`railwear.wear.power` (the only module that imports it).
"""

import warp as wp

from .fastsim import _strip_consts, fastsim_cell

wp.set_module_options({"enable_backward": False})

#: wear laws of ``cell_wear``: 0 none, 1 energy, 2 Archard with the KTH map, 3 USFD T-gamma
LAW_NONE = wp.constant(0)
LAW_ENERGY = wp.constant(1)
LAW_KTH = wp.constant(2)
LAW_USFD = wp.constant(3)


@wp.func
def _bin_below(edges: wp.array(dtype=wp.float64), v: wp.float64, strict: int):
    # the last bin k in [0, nb - 1] whose lower edge lies below v (edges[k] <= v, or < v when
    # strict), 0 when none does (binary search)
    k0 = int(0)
    k1 = edges.shape[0] - 1
    while k1 - k0 > 1:
        km = (k0 + k1) // 2
        below = edges[km] <= v
        if strict != 0:
            below = edges[km] < v
        if below:
            k0 = km
        else:
            k1 = km
    return k0


@wp.func
def _overlap(edges: wp.array(dtype=wp.float64), k: int, lo: wp.float64, hi: wp.float64):
    # overlap [m] of [lo, hi] with bin k, the end bins reaching out to take what lies beyond
    nb = edges.shape[0] - 1
    e0 = edges[k]
    e1 = edges[k + 1]
    if k == 0:
        e0 = wp.min(e0, lo)
    if k == nb - 1:
        e1 = wp.max(e1, hi)
    return wp.min(hi, e1) - wp.max(lo, e0)


@wp.func
def _add_to_bins(out: wp.array2d(dtype=wp.float64), ramp: wp.array2d(dtype=wp.float64),
                 cover: wp.array2d(dtype=wp.int32), r: int, edges: wp.array(dtype=wp.float64),
                 lo: wp.float64, hi: wp.float64, total: wp.float64):
    # spread total uniformly over [lo, hi] onto the bins of row r (the end bins take the rest):
    # the two bins that hold the interval's ends get their share in out [amount]; the bins between,
    # which the interval covers whole, get its density total / (hi - lo) as a step up at the first
    # and down after the last in ramp, and +1 / -1 in cover (summed along the row afterwards,
    # ``railwear.wear.power._bins_density``): two adds instead of one per covered bin
    width = hi - lo
    k0 = _bin_below(edges, lo, 0)
    k1 = wp.max(_bin_below(edges, hi, 1), k0)
    ov = _overlap(edges, k0, lo, hi)
    if ov > wp.float64(0.0):
        wp.atomic_add(out, r, k0, total * ov / width)
    if k1 > k0:
        ov = _overlap(edges, k1, lo, hi)
        if ov > wp.float64(0.0):
            wp.atomic_add(out, r, k1, total * ov / width)
    if k1 > k0 + 1:
        q = total / width
        wp.atomic_add(ramp, r, k0 + 1, q)
        wp.atomic_add(ramp, r, k1, -q)
        wp.atomic_add(cover, r, k0 + 1, 1)
        wp.atomic_add(cover, r, k1, -1)


@wp.kernel
def bins_to_density(out: wp.array2d(dtype=wp.float64), ramp: wp.array2d(dtype=wp.float64),
                    cover: wp.array2d(dtype=wp.int32), widths: wp.array(dtype=wp.float64)):
    # one thread per row, in place: out [amount] becomes the density per unit arc length, the end
    # bins' amounts over their widths plus the running sum of the ramp where the running count of
    # covering strips is positive (bins no strip covers stay exactly zero)
    r = wp.tid()
    run = wp.float64(0.0)
    count = int(0)
    for k in range(out.shape[1]):
        run = run + ramp[r, k]
        count = count + cover[r, k]
        d = out[r, k] / widths[k]
        if count > 0:
            d = d + run
        out[r, k] = d


@wp.func
def cell_wear(law: int, lawp: wp.array(dtype=wp.float64), p: wp.float64, slide: wp.float64, pw: wp.float64,
              V: wp.float64):
    # depth rate [m/s] of a cell (railwear.wear.WearLaw.cell_depth_rate); lawp per law:
    #   energy: [beta / rho];  KTH: [k1, k2, k3, k4, H, v_12, v_23];
    #   USFD: [nb, breaks (nb), slopes (nb+1), offsets (nb+1), floors (nb+1), rho]
    r = wp.float64(0.0)
    if law == LAW_ENERGY:
        r = pw * lawp[0]
    elif law == LAW_KTH:
        k = lawp[3]
        if slide < lawp[5]:
            k = lawp[1]
        elif slide <= lawp[6]:
            k = lawp[2]
        if p >= wp.float64(0.8) * lawp[4]:
            k = lawp[0]
        r = k * p * slide / lawp[4]
    elif law == LAW_USFD:
        nb = int(lawp[0])
        tg = pw / V * wp.float64(1.0e-6)
        reg = int(0)
        for i in range(nb):
            if lawp[1 + i] <= tg:
                reg = i + 1
        rate = lawp[1 + nb + reg] * tg + lawp[2 + 2 * nb + reg]
        rate = wp.max(rate, lawp[3 + 3 * nb + reg])
        r = rate * wp.float64(1.0e-3) / lawp[4 + 4 * nb] * V
    return r


@wp.kernel
def strips_to_profile(
    y: wp.array2d(dtype=wp.float64),
    dy: wp.array(dtype=wp.float64),
    strip_power: wp.array2d(dtype=wp.float64),
    power_density: wp.array3d(dtype=wp.float64),
    dx: wp.array(dtype=wp.float64),
    use_density: int,
    s_contact: wp.array(dtype=wp.float64),
    scale: wp.array(dtype=wp.float64),
    weight: wp.array(dtype=wp.float64),
    row: wp.array(dtype=wp.int32),
    edges: wp.array(dtype=wp.float64),
    out: wp.array2d(dtype=wp.float64),
    ramp: wp.array2d(dtype=wp.float64),
    cover: wp.array2d(dtype=wp.int32),
):
    tid = wp.tid()
    ny = y.shape[1]
    p = tid // ny
    j = tid - p * ny
    P = wp.float64(0.0)
    if use_density != 0:
        nx = power_density.shape[1]
        for i in range(nx):
            P = P + power_density[p, i, j]
        P = P * dx[p]
    else:
        P = strip_power[p, j]
    total = weight[p] * P * dy[p]
    if total != wp.float64(0.0):
        sc = scale[p]
        half = wp.float64(0.5) * dy[p] * wp.abs(sc)
        sm = s_contact[p] + sc * y[p, j]
        _add_to_bins(out, ramp, cover, row[p], edges, sm - half, sm + half, total)


@wp.struct
class HertzStrips:
    """The inputs of the fused kernels: the unit template (ux, uy: cell centres of the unit
    square's grid; upr: the unit Hertz pressure shape), per patch the FASTSIM constants (params,
    ``railwear.kernels.fastsim.fastsim_cell``), lateral semi-axis b [m], peak pressure p0 [Pa],
    contact point's arc length s_contact [m], weight, mirror flag and output row; the bound and
    scheme of FASTSIM, the wear law (LAW_*) and its parameters lawp, the wear rows' offset wear_row
    and the profile bins' edges [m]."""

    ux: wp.array(dtype=wp.float64)
    uy: wp.array(dtype=wp.float64)
    upr: wp.array2d(dtype=wp.float64)
    params: wp.array2d(dtype=wp.float64)
    b: wp.array(dtype=wp.float64)
    p0: wp.array(dtype=wp.float64)
    bound_mode: int
    scheme: int
    law: int
    lawp: wp.array(dtype=wp.float64)
    s_contact: wp.array(dtype=wp.float64)
    weight: wp.array(dtype=wp.float64)
    mirror: wp.array(dtype=wp.int32)
    row: wp.array(dtype=wp.int32)
    wear_row: int
    edges: wp.array(dtype=wp.float64)


@wp.func
def _wear_cell(xc: wp.float64, yj: wp.float64, ry: wp.float64, gx: wp.float64, i: int, j: int, p: int,
               H: HertzStrips, qx: wp.float64, qy: wp.float64, prev_in: int, spw: wp.float64, swr: wp.float64):
    # one FASTSIM cell of a Hertz strip, its power (and the law's wear rate) added to the strip sums
    nqx, nqy, sx, sy, pw, sl, inside = fastsim_cell(
        xc, yj, wp.float64(0.0), ry, gx, H.params, p, H.bound_mode, H.scheme, qx, qy, prev_in)
    if inside == 1:
        spw = spw + pw
        if H.law != LAW_NONE:
            slide = wp.float64(0.0)
            if sl == 1:
                slide = wp.sqrt(sx * sx + sy * sy)
            swr = swr + cell_wear(H.law, H.lawp, H.p0[p] * H.upr[i, j], slide, pw, H.params[p, 9])
    return nqx, nqy, inside, spw, swr


@wp.func
def _wear_strip_out(j: int, spw: wp.float64, swr: wp.float64, p: int, H: HertzStrips,
                    out: wp.array2d(dtype=wp.float64), ramp: wp.array2d(dtype=wp.float64),
                    cover: wp.array2d(dtype=wp.int32)):
    # a finished strip's power (row ``row``) and wear rate (row ``row + wear_row``) onto the bins
    # at s = s_contact +- y (minus on mirrored patches)
    ny = H.uy.shape[0]
    zero = wp.float64(0.0)
    bp = H.b[p]
    yj = bp * H.uy[j]
    dx = H.params[p, 12]
    # the strip width as the reference mapping takes it (the spacing of the mapped strip centres)
    dy = bp * H.uy[1] - bp * H.uy[0]
    sm = H.s_contact[p] + yj
    if H.mirror[p] != 0:
        dy = bp * H.uy[ny - 1] - bp * H.uy[ny - 2]
        sm = H.s_contact[p] - yj
    half = wp.float64(0.5) * dy
    total = H.weight[p] * (spw * dx) * dy
    if total != zero:
        _add_to_bins(out, ramp, cover, H.row[p], H.edges, sm - half, sm + half, total)
    if H.law != LAW_NONE:
        total = H.weight[p] * (swr * dx) * dy
        if total != zero:
            _add_to_bins(out, ramp, cover, H.row[p] + H.wear_row, H.edges, sm - half, sm + half, total)


@wp.kernel
def fastsim_wear_strips(
    H: HertzStrips,
    out: wp.array2d(dtype=wp.float64),
    ramp: wp.array2d(dtype=wp.float64),
    cover: wp.array2d(dtype=wp.int32),
):
    # one thread per (patch, strip) of Hertz patches on the unit template: x = a ux, y = b uy
    tid = wp.tid()
    ny = H.uy.shape[0]
    nx = H.ux.shape[0]
    p = tid // ny
    j = tid - p * ny
    zero = wp.float64(0.0)
    a = H.params[p, 11]
    yj = H.b[p] * H.uy[j]
    ry, gx = _strip_consts(H.params, p, yj)
    qx = zero
    qy = zero
    prev_in = int(0)
    spw = zero
    swr = zero
    for k in range(nx):
        i = nx - 1 - k
        qx, qy, prev_in, spw, swr = _wear_cell(a * H.ux[i], yj, ry, gx, i, j, p, H, qx, qy, prev_in, spw, swr)
    _wear_strip_out(j, spw, swr, p, H, out, ramp, cover)


@wp.kernel
def fastsim_wear_strips4(
    H: HertzStrips,
    out: wp.array2d(dtype=wp.float64),
    ramp: wp.array2d(dtype=wp.float64),
    cover: wp.array2d(dtype=wp.int32),
):
    # the CPU layout of fastsim_wear_strips: one thread per (patch, group of 4 strips), the 4
    # strips marched in lock step so that their independent recurrences overlap in the pipeline
    # (as railwear.kernels.fastsim.fastsim_strips4); strips beyond ny repeat the last one and
    # are not binned. The same cells in the same order: bit-identical to fastsim_wear_strips.
    tid = wp.tid()
    ny = H.uy.shape[0]
    nx = H.ux.shape[0]
    ng = (ny + 3) // 4
    p = tid // ng
    j0 = (tid - p * ng) * 4
    zero = wp.float64(0.0)
    a = H.params[p, 11]
    bp = H.b[p]
    ja = j0
    jb = wp.min(j0 + 1, ny - 1)
    jc = wp.min(j0 + 2, ny - 1)
    jd = wp.min(j0 + 3, ny - 1)
    ya = bp * H.uy[ja]
    yb = bp * H.uy[jb]
    yc = bp * H.uy[jc]
    yd = bp * H.uy[jd]
    rya, gxa = _strip_consts(H.params, p, ya)
    ryb, gxb = _strip_consts(H.params, p, yb)
    ryc, gxc = _strip_consts(H.params, p, yc)
    ryd, gxd = _strip_consts(H.params, p, yd)
    qxa = zero
    qya = zero
    ia = int(0)
    pwa = zero
    wra = zero
    qxb = zero
    qyb = zero
    ib = int(0)
    pwb = zero
    wrb = zero
    qxc = zero
    qyc = zero
    ic = int(0)
    pwc = zero
    wrc = zero
    qxd = zero
    qyd = zero
    id = int(0)
    pwd = zero
    wrd = zero
    for k in range(nx):
        i = nx - 1 - k
        xc = a * H.ux[i]
        qxa, qya, ia, pwa, wra = _wear_cell(xc, ya, rya, gxa, i, ja, p, H, qxa, qya, ia, pwa, wra)
        qxb, qyb, ib, pwb, wrb = _wear_cell(xc, yb, ryb, gxb, i, jb, p, H, qxb, qyb, ib, pwb, wrb)
        qxc, qyc, ic, pwc, wrc = _wear_cell(xc, yc, ryc, gxc, i, jc, p, H, qxc, qyc, ic, pwc, wrc)
        qxd, qyd, id, pwd, wrd = _wear_cell(xc, yd, ryd, gxd, i, jd, p, H, qxd, qyd, id, pwd, wrd)
    _wear_strip_out(ja, pwa, wra, p, H, out, ramp, cover)
    if j0 + 1 < ny:
        _wear_strip_out(jb, pwb, wrb, p, H, out, ramp, cover)
    if j0 + 2 < ny:
        _wear_strip_out(jc, pwc, wrc, p, H, out, ramp, cover)
    if j0 + 3 < ny:
        _wear_strip_out(jd, pwd, wrd, p, H, out, ramp, cover)
