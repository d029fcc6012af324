"""Figures of a load collective (a study with ``[[case]]`` tables), per case and in total.

Each function takes the contents of a result file (:func:`railwear.study.read_results`)
whose operator recorded the cases (``info["case_*"]``,
:class:`railwear.evolution.CollectiveOperator`) and returns a Figure:

* :func:`fig_case_weights` -- the cases' shares of the running distance and of the
  running time, with their running conditions;
* :func:`fig_case_wear` -- the wear depth each case contributes over the life, against
  the study's total, and the cases' weighted wear rates on the worn profile;
* :func:`fig_case_power_maps` -- the time-mean power density of each case over the life
  (one map per case) and of the route;
* :func:`fig_case_contact` -- each case's power over the life and its contact positions
  on the two wheels.

:func:`collective_figures` gives them by file name.
"""

from __future__ import annotations

import numpy as np

from .base import case_names, distance_axis, finish, new_figure, no_data
from .maps import fig_power_map

__all__ = ["fig_case_weights", "fig_case_wear", "fig_case_power_maps", "fig_case_contact", "collective_figures"]


def _cases(r):
    """(names, info) of a collective's result; ``names`` one per case."""
    info = r.get("info", {})
    n = np.shape(info.get("case_weight", np.zeros((1, 0))))[-1]
    names = case_names(r)
    return [names.get(i, f"case {i}") for i in range(n)], info


def _condition(info, i) -> str:
    """The running condition of case ``i`` in words (last record)."""
    R = float(info["case_radius"][-1, i])
    V = float(info["case_speed"][-1, i])
    if not np.isfinite(R):
        where = "tangent"
    else:
        side = "right" if info["case_side"][-1, i] > 0 else "left"
        where = f"R {R:,.0f} m {side}, h {1e3 * float(info['case_superelevation'][-1, i]):.0f} mm"
    return f"{where}\n{V:.0f} m/s ({3.6 * V:.0f} km/h)"


def fig_case_weights(r):
    """The cases' shares of the running distance (their normalised weights) and of the running time [%]."""
    names, info = _cases(r)
    fig = new_figure((max(6.0, 1.6 * len(names) + 2), 4.5))
    ax = fig.add_subplot()
    if not names:
        no_data(ax, "no load cases recorded")
        return finish(fig)
    x = np.arange(len(names))
    wd = 100 * np.asarray(info["case_weight"][-1], dtype=float)
    wt = 100 * np.asarray(info["case_time_share"][-1], dtype=float)
    b1 = ax.bar(x - 0.2, wd, 0.4, label="share of the running distance (weight)", color="C0")
    ax.bar(x + 0.2, wt, 0.4, label="share of the running time", color="C1")
    for rect, v in zip(b1, wd):
        ax.annotate(f"{v:.3g} %", (rect.get_x() + rect.get_width() / 2, v), ha="center", va="bottom", fontsize=8)
    labels = [_condition(info, i) for i in range(len(names))]
    labels = [c if c.split("\n")[0] == n else f"{n}\n{c}" for n, c in zip(names, labels)]
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("share [%]")
    ax.set_ylim(0, 1.15 * max(float(np.max(wd)), float(np.max(wt))))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title("load collective: the cases and their weights")
    return finish(fig)


def _contributions(r, info):
    """Each case's contribution to the wear depth at each record [m], (n_rec, n_cases, n): the
    trapezoidal integral over the recorded states of ``weight_c * case_rate_c`` in the distance."""
    d = np.asarray(r["distance"], dtype=float)
    F = np.asarray(info["case_weight"], dtype=float)[:, :, None] * np.asarray(info["case_rate"], dtype=float)
    out = np.zeros_like(F)
    if d.size > 1:
        inc = 0.5 * (F[1:] + F[:-1]) * np.diff(d)[:, None, None]
        out[1:] = np.cumsum(inc, axis=0)
    return out


def fig_case_wear(r):
    """Wear per case and in total.

    Left: the wear depth [mm] along the profile at the last recorded state (the study's,
    black) and each case's contribution, the integral of its weighted wear rate
    ``w_c F_c`` over the recorded states (trapezoidal; their sum, dashed, differs from
    the study's by the integrator's error: it sees more stages than the records).
    Right: each case's weighted wear rate ``w_c F_c`` [mm per 1000 km] on the new
    (thin) and the worn profile (thick).
    """
    names, info = _cases(r)
    fig = new_figure((12, 4.8))
    a1, a2 = fig.subplots(1, 2)
    if not names or "case_rate" not in info:
        no_data(a1, "no load cases recorded")
        return finish(fig)
    s = np.asarray(r["s"], dtype=float) * 1e3
    contrib = _contributions(r, info)
    W = np.asarray(r["w"], dtype=float)
    a1.plot(s, W[-1] * 1e3, "k-", lw=2, label=f"study ({r['distance'][-1] / 1e3:,.0f} km)")
    for i, n in enumerate(names):
        a1.plot(s, contrib[-1, i] * 1e3, color=f"C{i}", lw=1.2, label=n)
    a1.plot(s, contrib[-1].sum(axis=0) * 1e3, "k--", lw=1, label="sum of the cases (records)")
    a1.set_xlabel("arc length s on the new wheel profile [mm]")
    a1.set_ylabel("wear depth [mm]")
    a1.set_title("wear depth by load case")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    F = np.asarray(info["case_weight"], dtype=float)[:, :, None] * np.asarray(info["case_rate"], dtype=float)
    for i, n in enumerate(names):
        a2.plot(s, F[0, i] * 1e9, color=f"C{i}", lw=0.7, alpha=0.7)
        a2.plot(s, F[-1, i] * 1e9, color=f"C{i}", lw=1.6, label=n)
    a2.set_xlabel("arc length s on the new wheel profile [mm]")
    a2.set_ylabel("weighted wear rate w$_c$ F$_c$ [mm per 1000 km]")
    a2.set_title("wear rate by load case (thin: new profile, thick: worn)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    return finish(fig, suptitle="load collective: wear of the wheel per case (mean of the two wheels)")


def fig_case_power_maps(r):
    """The time-mean power density along the profile over the life: the route's and one map per case."""
    names, info = _cases(r)
    n = len(names) + 1
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig = new_figure((6.4 * ncol, 4.2 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    fig_power_map(r, ax=axes[0])
    axes[0].set_title("route (time mean over the cases)", fontsize=10)
    P = info.get("case_power")
    for i, name in enumerate(names):
        ax = axes[i + 1]
        rc = {"s": r["s"], "distance": r["distance"], "power": np.asarray(P[:, i], dtype=float)}
        fig_power_map(rc, ax=ax)
        cond = _condition(info, i).replace(chr(10), ", ")
        ax.set_title(cond if cond.startswith(name) else f"{name}: {cond}", fontsize=9)
    for ax in axes[n:]:
        ax.set_visible(False)
    return finish(fig, suptitle="mean frictional power density along the profile, per load case")


def _contact_at(r, info, y):
    """Primary contact positions s_wheel [m] (n_rec, 2) of the wheels at lateral shifts ``y`` (n_rec,),
    interpolated in the recorded contact table (``contact_s`` at ``contact_y``, yaw 0)."""
    cs = np.asarray(info.get("contact_s"), dtype=float)
    ys = r.get("contact_y")
    out = np.full((y.size, 2), np.nan)
    if ys is None or cs.ndim != 3:
        return out
    for j in range(y.size):
        for wheel in range(2):
            v = cs[j, :, wheel]
            ok = np.isfinite(v)
            if np.sum(ok) >= 2 and ys[ok][0] <= y[j] <= ys[ok][-1]:
                out[j, wheel] = np.interp(y[j], ys[ok], v[ok])
    return out


def fig_case_contact(r):
    """Each case's power over the life and its contact positions on the two wheels.

    Left: the case's time-mean power integrated over the profile [W/m] against distance
    (``case_line_power``; the route's, black, is the time-weighted mean). Right: the
    contact position s_wheel [mm] of the left (solid) and right (dashed) wheel at the
    case's mean lateral position (``case_y_mean``; from the recorded contact table at
    yaw 0, within its range of lateral shifts).
    """
    names, info = _cases(r)
    fig = new_figure((12, 4.8))
    a1, a2 = fig.subplots(1, 2)
    if not names:
        no_data(a1, "no load cases recorded")
        return finish(fig)
    d = np.asarray(r["distance"], dtype=float) / 1e3
    lp = np.asarray(info["case_line_power"], dtype=float)
    ts = np.asarray(info["case_time_share"], dtype=float)
    for i, n in enumerate(names):
        a1.plot(d, lp[:, i], "o-", ms=3, color=f"C{i}", label=n)
    a1.plot(d, np.sum(ts * lp, axis=1), "ks-", ms=3, label="route (time mean)")
    distance_axis(a1, "mean power integrated over the profile [W/m]")
    a1.set_title("frictional power of the wheel per load case")
    a1.legend(fontsize=8)
    ym = np.asarray(info.get("case_y_mean", np.full_like(lp, np.nan)), dtype=float)
    drawn = False
    for i, n in enumerate(names):
        sw = _contact_at(r, info, ym[:, i]) * 1e3
        for wheel, ls in ((0, "-"), (1, "--")):
            if np.any(np.isfinite(sw[:, wheel])):
                drawn = True
                a2.plot(d, sw[:, wheel], ls, marker="o", ms=3, color=f"C{i}",
                        label=f"{n}, {'left' if wheel == 0 else 'right'} wheel (y {1e3 * np.nanmean(ym[:, i]):+.1f} mm)")
    if not drawn:
        no_data(a2, "no contact positions recorded")
    distance_axis(a2, "contact position s_wheel on the profile [mm]")
    a2.set_title("contact positions at each case's mean lateral shift")
    a2.legend(fontsize=7)
    return finish(fig, suptitle="load collective: power and contact positions per case")


def collective_figures(r) -> dict:
    """The figures of a load collective by file name: ``collective_weights.png``,
    ``collective_wear.png``, ``collective_power_maps.png``, ``collective_contact.png``."""
    return {"collective_weights.png": fig_case_weights(r), "collective_wear.png": fig_case_wear(r),
            "collective_power_maps.png": fig_case_power_maps(r), "collective_contact.png": fig_case_contact(r)}
