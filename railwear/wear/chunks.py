"""The running means of members over chunks of a run: one member's mean over complete hunting
cycles (:class:`_Member`) and the chunked run of many (:func:`run_chunks`), used by the wheel's
(:func:`railwear.wear.mean_wear_power`) and the rail's (:func:`railwear.wear.rail_wear_per_passage`)
time means."""

from __future__ import annotations

import numpy as np

from .._timing import timed
from ..wheelset import classify_motion
from .sampling import _FIELDS, FLANGE_ANGLE, _patch_power, _stepper, sample_times


class _Member:
    """The running mean of one trajectory (complete hunting cycles, carried samples).

    Sums are kept per wheelset (``n_ws``: 1 for the wheelset, 2 for the bogie); the member's
    power is their mean (the mean over the vehicle's wheels), the convergence test runs on it,
    and the cut into complete cycles, the motion class and the phase plane are those of the
    lateral motion of the first (the leading) wheelset, state 0."""

    def __init__(self, n_s, n_q=1, n_ws=1):
        # sums (n_ws, n_q, n_s): the power and, with a cell-wise wear law, the wear rate
        self.total, self.carry = np.zeros((n_ws, n_q, n_s)), np.zeros((n_ws, n_q, n_s))
        self.n_samp = self.n_carry = 0
        self.mean_prev, self.hist, self.ys = None, [], []
        self.flange, self.max_angle, self.t_done, self.converged = 0, 0.0, 0.0, False
        self.phase = np.zeros((0, 2))

    def cut(self, y):
        """Index of the last upward crossing of y through the chunk's mid-range (n_t if none)."""
        yv = y - 0.5 * (y.max() + y.min())
        up = np.flatnonzero((yv[:-1] < 0) & (yv[1:] >= 0)) + 1
        moving = 0.5 * np.ptp(y) > 1e-6
        return int(up[-1]) if (moving and up.size) else y.size

    def add(self, smp, j, cut, acc, tc, tol, n_stable, min_chunks):
        """Take chunk samples ``smp[j]`` with accumulated sums ``acc`` (2, n_ws, n_q, n_s) (before /
        after the cut); True when converged (on the power, the mean over the wheelsets)."""
        y = smp["states"][j, :, 0]
        self.ys.append(y)
        self.phase = smp["states"][j][:, [0, 2]]
        loaded = smp["valid"][j] & (smp["normal_force"][j] > 0)
        ang = np.abs(smp["angle"][j])
        if np.any(loaded):
            self.max_angle = max(self.max_angle, float(np.max(ang[loaded])))
        # a sample counts as flange contact when any wheel (of any wheelset) has one
        self.flange += int(np.sum(np.any(loaded & (ang > FLANGE_ANGLE), axis=tuple(range(1, loaded.ndim)))))
        self.t_done += tc
        n_t = y.size
        if cut > 0:
            self.total += self.carry + acc[0]
            self.n_samp += self.n_carry + cut
            self.carry = acc[1].copy()
            self.n_carry = n_t - cut
        else:
            self.carry += acc[1]
            self.n_carry += n_t
        if self.n_samp == 0:
            return False
        mean = self.total[:, 0].mean(axis=0) / self.n_samp
        if self.mean_prev is not None:
            # L2 norms as element-wise sums: a BLAS dot of a long profile grid wakes OpenBLAS's
            # threads, whose spinning then slows the kernels' threads on a small CPU
            d = mean - self.mean_prev
            nrm = float(np.sqrt(np.sum(mean * mean)))
            self.hist.append(float(np.sqrt(np.sum(d * d))) / nrm if nrm > 0 else 0.0)
            if (len(self.hist) + 1 >= min_chunks and len(self.hist) >= n_stable
                    and all(h < tol for h in self.hist[-n_stable:])):
                self.converged = True
        self.mean_prev = mean
        return self.converged

    def result(self, dt_sample):
        """(mean power (n_s,), samples, motion, amplitude, flange fraction, y mean, mean wear
        rate (n_s,) or None, mean power per slot (n_ws, n_s), mean wear rate per slot or None)."""
        total, n = (self.total, self.n_samp) if self.n_samp else (self.carry, self.n_carry)
        y = np.concatenate(self.ys) if self.ys else np.zeros(0)
        motion, amp = classify_motion(np.arange(y.size) * dt_sample, y) if y.size else ("steady", 0.0)
        per = total / max(n, 1)                        # (n_ws, n_q, n_s)
        mean = per.mean(axis=0)
        return (mean[0], int(n), motion, float(amp), self.flange / max(y.size, 1),
                float(np.mean(y)) if y.size else 0.0, mean[1] if mean.shape[0] > 1 else None, per[:, 0],
                per[:, 1] if per.shape[1] > 1 else None)


def _fold_wheelsets(smp, rows, n_ws):
    """The samples of n members with the wheelset axis (n, n_t, n_ws, ...) as n n_ws rows of
    one wheelset each (n n_ws, n_t, ...), member-major, and their output rows: row r of a
    member becomes r n_ws + w (so that the accumulation keeps each wheelset's sums apart)."""
    if n_ws == 1:
        return smp, rows
    out = {}
    for f in _FIELDS:
        v = np.moveaxis(smp[f], 2, 1)
        out[f] = v.reshape((-1,) + v.shape[2:])
    r = rows[:, None, :] * n_ws + np.arange(n_ws)[None, :, None]
    return out, r.reshape(-1, rows.shape[1])


def run_chunks(transient, chunk, Q, members, sums, *, t_transient, t_chunk, dt_sample, t_max, tol, n_stable,
               min_chunks, timings, group=None, n_groups=1):
    """The chunked run of the members ``Q`` (K, n_state) to their running means: the loop of the
    wheel's (:func:`_run_members`) and the rail's (:func:`railwear.wear.rail_wear_per_passage`) means.

    ``transient(Q, t)`` and ``chunk(q, t_out, active)`` are :func:`_stepper`'s; ``members`` (K
    :class:`_Member`) take each chunk's sums; ``sums(smp, rows, active)`` solves a chunk's
    patches (``smp`` the samples of the members ``active``, the first sample dropped;
    ``rows`` (n_active, n_out - 1) the accumulation row of each sample: 2 j before member j's
    cut, 2 j + 1 after it) and returns (sums indexed by member j of the chunk, timings [s]).
    Each chunk is one engine call for all members still running; a member stops at its own
    converged mean (:meth:`_Member.add`). ``group`` (K,) numbers the members' groups (0 ..
    ``n_groups`` - 1), each with its own history. ``timings`` [s] is added to (its keys: "ode"
    here, the others from ``sums``'). Returns (histories (n_groups lists of the largest relative change of
    the group's members after each chunk it ran), loaded samples per member (K,))."""
    K = Q.shape[0]
    group = np.zeros(K, dtype=int) if group is None else np.asarray(group, dtype=int)
    with timed(timings, "ode"):
        q = transient(Q, t_transient) if t_transient > 0 else Q.copy()
    active = np.arange(K)
    hists = [[] for _ in range(n_groups)]
    n_patch = np.zeros(K, dtype=int)
    t_done, k_smp = 0.0, 0
    while active.size and t_done < t_max - 1e-12:
        tc = min(t_chunk, t_max - t_done)
        t_out, k_smp = sample_times(tc, dt_sample, k_smp)
        n_out = t_out.size
        with timed(timings, "ode"):
            smp, q_end = chunk(q[active], t_out, active)
        q[active] = q_end
        smp = {k: v[:, 1:] for k, v in smp.items()}      # the first sample is the previous chunk's last
        cuts = np.array([members[i].cut(smp["states"][j, :, 0]) for j, i in enumerate(active)])
        rows = 2 * np.arange(active.size)[:, None] + (np.arange(n_out - 1)[None, :] >= cuts[:, None])
        acc, tm = sums(smp, rows, active)
        for k in timings:
            timings[k] += tm.get(k, 0.0)
        loaded = smp["valid"] & (smp["normal_force"] > 0)
        n_patch[active] += loaded.reshape(active.size, -1).sum(axis=1)
        t_done += tc
        done = np.array([members[i].add(smp, j, cuts[j], acc[j], tc, tol, n_stable, min_chunks)
                         for j, i in enumerate(active)])
        for g in np.unique(group[active]):
            ch = [members[i].hist[-1] for i in active if group[i] == g and members[i].hist]
            if ch:
                hists[g].append(max(ch))
        active = active[~done]
    return hists, n_patch


def _run_members(model, ws_model, n_ws, V, Q, s_grid, *, engine, sim_kw, curve, track, t_transient, t_chunk,
                 dt_sample, t_max, tol, n_stable, min_chunks, tangential, normal, nx, ny, bound, law,
                 group=None, n_groups=1, sides=False):
    """The chunked run of the members ``Q`` (K, n_state) to their running means (:func:`run_chunks`).

    ``V`` [m/s] one speed or one per member (K,), ``curve`` / ``track`` as for :func:`_stepper`.
    Each chunk's samples are one batch of patches (:func:`_patch_power`, each patch at its
    member's speed) accumulated per member. ``group`` (K,) numbers the members' groups (0 ..
    ``n_groups`` - 1: the cases of :func:`railwear.wear.mean_wear_powers`), each with its own
    history. Returns (members, histories (n_groups lists of the largest relative change of the
    group's members after each chunk it ran), patches per member (K,), timings [s]).
    ``sides``: each member keeps the sums of its two wheels apart, as 2 ``n_ws`` slots
    (wheelset-major: slot 2 ws + w, :func:`_patch_power`)."""
    transient, chunk = _stepper(model, engine, V, sim_kw, curve=curve, track=track)
    K = Q.shape[0]
    Vm = None if np.ndim(V) == 0 else np.asarray(V, dtype=float)
    timings = {"ode": 0.0, "patch_build": 0.0, "patch_solve": 0.0, "accumulate": 0.0}
    n_q = 1 if law is None else 2
    n_sl = 2 * n_ws if sides else n_ws
    members = [_Member(s_grid.size, n_q, n_sl) for _ in range(K)]

    def sums(smp, rows, active):
        # every wheelset's contacts are patches of their own: its rows (member, before/after the cut, wheelset)
        smp_w, rows_w = _fold_wheelsets(smp, rows, n_ws)
        Vp = V if Vm is None else np.repeat(Vm[active], n_ws)    # the speed of each row of smp_w
        acc, _, tm = _patch_power(ws_model, Vp, smp_w, rows_w, 2 * active.size * n_ws, s_grid,
                                  tangential=tangential, normal=normal, nx=nx, ny=ny, bound=bound, law=law,
                                  sides=sides)
        return acc.reshape(active.size, 2, n_sl, n_q, s_grid.size), tm

    hists, n_patch = run_chunks(transient, chunk, Q, members, sums, t_transient=t_transient, t_chunk=t_chunk,
                                dt_sample=dt_sample, t_max=t_max, tol=tol, n_stable=n_stable,
                                min_chunks=min_chunks, timings=timings, group=group, n_groups=n_groups)
    return members, hists, n_patch, timings
