"""Figures of a wear study, drawn from the contents of its result file.

Each function takes the :class:`railwear.study.StudyResults` of
:func:`railwear.study.read_results` (``r``, or a dict of its keys) and returns a :class:`matplotlib.figure.Figure`:

* :func:`fig_wear_profiles` -- the wheel profile new and worn at several distances (wear
  magnified) and the wear depth w(s) against the profile coordinate;
* :func:`fig_power_map` -- the time-mean frictional power density along the profile over
  the wheel's life (distance against profile coordinate, colour = power);
* :func:`fig_wear_map` -- the wear depth along the profile over the wheel's life (distance
  against profile coordinate, colour = depth);
* :func:`fig_wear_power` -- the frictional power of the wheel (integrated over the profile)
  against distance, one point per recorded state (Fig. 11);
* :func:`fig_conicity` -- equivalent conicity against distance (when recorded);
* :func:`fig_contact_positions` -- primary contact positions on the wheel against distance;
* :func:`fig_wheel_measures` -- the EN 15313 wheel measures (S_d, S_h, q_R) and the diameter
  loss against distance (when recorded);
* :func:`fig_steps` -- step sizes and wear per step of the integrator;
* :func:`fig_limit_cycles` -- the members' limit cycles in the phase plane on the new and
  the worn profile (and :func:`railwear.plots.attractor_shares_figure`, the attractor
  shares over the life);
* :mod:`railwear.plots.collective` -- a load collective's figures per case and in total.

:func:`study_figures` gives all of them by file name, :func:`plot_results`
draws them from a result file into a folder.
"""

from __future__ import annotations

import pathlib

import matplotlib
import numpy as np

from .base import (case_names, distance_axis, figure_axes, finish, new_figure, no_data, point_normals, save_figure,
                   spread_indices)
from .ensemble import attractor_shares_figure
from .maps import POWER_MAP_LOG_RANGE, fig_power_map, fig_wear_map  # noqa: F401  (study figures; the constant for callers)

__all__ = ["fig_wear_profiles", "fig_power_map", "fig_wear_map", "fig_wear_power", "fig_conicity", "fig_contact_positions",
           "fig_wheel_measures", "fig_steps", "fig_limit_cycles", "study_figures", "plot_results", "DPI"]

#: resolution of the study figures [dots per inch]
DPI = 120


def fig_wear_profiles(r, magnify=None):
    """The wheel profile new and worn, and the normal wear depth against arc length.

    Parameters
    ----------
    r : dict
        Contents of a result file (:func:`railwear.study.read_results`).
    magnify : float, optional
        Factor on the wear depth in the profile panel (default: the wear shows
        about 2 mm at its deepest, at least x1).

    Returns
    -------
    Figure
        Two panels (profiles, wear depth) when the file holds the reference
        wheel profile and some wear, else the wear-depth panel alone.
    """
    s = r["s"] * 1e3
    d = r["distance"] / 1e6  # 1000 km
    W = r["w"]
    ref = r["reference"]
    idx = spread_indices(len(d), 6)
    wmax = float(np.nanmax(W)) if W.size else 0.0
    has_ref = "wheel_y" in ref and ref["wheel_y"].shape == r["s"].shape and wmax > 0
    fig = new_figure((8, 8 if has_ref else 4.5))
    axes = fig.subplots(2 if has_ref else 1, 1, squeeze=False)[:, 0]
    cmap = matplotlib.colormaps["viridis"]
    ax = axes[0]
    if has_ref:
        y0, z0 = ref["wheel_y"], ref["wheel_z"]
        # normals of the reference profile (out of the material, +z on the tread)
        ny, nz = point_normals(y0, z0)
        if magnify is None:
            magnify = max(1.0, round(2e-3 / wmax))
        ax.plot(y0 * 1e3, z0 * 1e3, "k-", lw=1.2, label="new")
        for j, i in enumerate(idx[1:]):
            wy = y0 - magnify * W[i] * ny
            wz = z0 - magnify * W[i] * nz
            ax.plot(wy * 1e3, wz * 1e3, color=cmap(j / max(1, len(idx) - 2)), lw=1,
                    label=f"{d[i] * 1e3:,.0f} km")
        ax.set_xlabel("wheel lateral coordinate y [mm] (flange at y < 0)")
        ax.set_ylabel("radius increase z [mm]")
        ax.set_title(f"wheel profile, new and worn (wear magnified x{magnify:g})")
        ax.invert_yaxis()
        ax.legend(fontsize=8)
    ax = axes[-1]
    for j, i in enumerate(idx):
        ax.plot(s, W[i] * 1e3, color=cmap(j / max(1, len(idx) - 1)), lw=1, label=f"{d[i] * 1e3:,.0f} km")
    ax.set_xlabel("arc length s on the new wheel profile [mm]")
    ax.set_ylabel("wear depth w (worn minus new, normal) [mm]")
    ax.set_title("normal wear depth over the distance run")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return finish(fig)


def _line_power(r):
    """Mean power of each record integrated over the profile's arc length [W/m], (n_rec,) (NaN: none)."""
    P = np.asarray(r["power"], dtype=np.float64)
    s = np.asarray(r["s"], dtype=np.float64)
    if P.ndim != 2 or P.shape[0] == 0 or P.shape[1] != s.size:
        return np.full(np.size(r["distance"]), np.nan)
    out = np.trapezoid(np.nan_to_num(P), s, axis=1)
    return np.where(np.all(np.isnan(P), axis=1), np.nan, out)


def fig_wear_power(r, *, ax=None):
    """Fig. 11: the frictional power of the wheel over its life, one point per recorded state.

    The time-mean power density of each record integrated over the profile's
    arc length [W/m] (left axis) and times the wheel's circumference, the total
    power [W] (right axis), against the distance run [km]. Filled markers:
    converged time means (``info["converged"]``), open: not converged (a fixed
    averaging window, or ``t_max`` reached). Where the file holds uniqueness
    checks (means from other initial states, ``info["uniqueness_line_power"]``)
    they are drawn as crosses. ``ax``: draw into this axis.
    """
    fig, ax, owned = figure_axes(ax, (7, 4.5))
    d = np.asarray(r["distance"], dtype=np.float64) / 1e3
    lp = _line_power(r)
    info = r.get("info", {})
    if d.size and np.any(np.isfinite(lp)):
        ax.plot(d, lp, "-", color="C0", lw=1, zorder=2, gid="wear-power")
        conv = np.asarray(info.get("converged", np.full(d.shape, np.nan)), dtype=np.float64).reshape(-1)
        if conv.shape != d.shape:
            conv = np.full(d.shape, np.nan)
        groups = ((conv > 0.5, "converged mean", "C0"), (conv <= 0.5, "not converged", "none"),
                  (~np.isfinite(conv), "mean (convergence not recorded)", "C0"))
        for m, lab, face in groups:
            if np.any(m):
                ax.plot(d[m], lp[m], "o", ms=5, mec="C0", mfc=face, ls="none", label=lab, zorder=3)
        chk = info.get("uniqueness_line_power")
        if chk is not None:
            chk = np.asarray(chk, dtype=np.float64)
            if chk.shape[:1] == d.shape and np.any(np.isfinite(chk)):
                dd = np.broadcast_to(d.reshape((-1,) + (1,) * (chk.ndim - 1)), chk.shape)
                ax.plot(dd.ravel(), chk.ravel(), "x", color="C3", ms=6, ls="none",
                        label="means from other initial states (uniqueness check)", zorder=4)
        C = r.get("attrs", {}).get("circumference_m")
        if C is not None and np.isfinite(float(C)) and float(C) > 0:
            C = float(C)
            sec = ax.secondary_yaxis("right", functions=(lambda p: p * C, lambda p: p / C))
            sec.set_ylabel(f"total power of the wheel [W] (x circumference {C:.3g} m)")
        ax.set_ylim(0.0, 1.08 * float(np.nanmax(lp)) if np.nanmax(lp) > 0 else 1.0)
        ax.legend(fontsize=8, loc="best")
    else:
        no_data(ax, "no power recorded")
    distance_axis(ax, "mean power integrated over the profile [W/m]")
    ax.set_title("frictional power of the wheel over its life (time mean per recorded state)")
    return finish(fig, owned)


def fig_conicity(r, *, ax=None):
    """Equivalent conicity [-] against distance [km] (the operator's ``conicity`` record)."""
    fig, ax, owned = figure_axes(ax, (7, 4))
    d = r["distance"] / 1e3
    c = r["info"].get("conicity")
    if c is not None and np.any(np.isfinite(c)):
        ax.plot(d, c, "o-", ms=3)
        amp = r["config"].get("output", {}).get("conicity_amplitude")
        if amp is None:  # a file written without the key: the schema's default
            from ..study import SCHEMA

            amp = SCHEMA["output"]["conicity_amplitude"].default
        ax.set_title(f"equivalent conicity (EN 15302, amplitude {amp:g} mm)")
    else:
        no_data(ax, "conicity not recorded by this operator")
    distance_axis(ax, "equivalent conicity [-]")
    return finish(fig, owned)


def fig_contact_positions(r, *, ax=None):
    """Contact positions on the wheel profile [mm] against distance [km].

    A wheelset study records the right wheel's contact at a few lateral
    shifts (one line each); the synthetic operator records the centroid per
    hunting phase (grey lines, extremes in blue).
    """
    fig, ax, owned = figure_axes(ax, (7, 4.5))
    d = r["distance"] / 1e3
    cs = r["info"].get("contact_s")
    if cs is not None and cs.size:
        cs = np.asarray(cs)
        if cs.ndim == 3:  # (n_rec, n_y, 2): right wheel, selected lateral shifts
            ys = r.get("contact_y")
            for i in spread_indices(cs.shape[1], 5):
                lab = f"y = {ys[i] * 1e3:+.1f} mm" if ys is not None else f"#{i}"
                ax.plot(d, cs[:, i, 1] * 1e3, "-", label=f"right wheel, {lab}")
            ax.legend(fontsize=8)
        else:  # (n_rec, n_phase): centroid per hunting phase (synthetic operator)
            ax.plot(d, cs * 1e3, "-", lw=0.6, color="0.4")
            ax.plot(d, np.nanmin(cs, axis=1) * 1e3, "b-", label="extremes")
            ax.plot(d, np.nanmax(cs, axis=1) * 1e3, "b-")
            ax.legend(fontsize=8)
        ax.set_ylabel("contact position s_wheel [mm]")
    else:
        no_data(ax, "contact positions not recorded")
    distance_axis(ax)
    ax.set_title("contact points on the wheel profile over the distance")
    return finish(fig, owned)


#: the panels of :func:`fig_wheel_measures`: (``info`` key, panel title, axis label)
WHEEL_MEASURE_PANELS = (("flange_thickness", "flange thickness", "S$_d$ [mm]"),
                        ("flange_height", "flange height", "S$_h$ [mm]"),
                        ("flange_slope", "flange slope", "q$_R$ [mm]"),
                        ("diameter_loss", "diameter loss at the tape circle", "diameter loss [mm]"))


def fig_wheel_measures(r):
    """The EN 15313 wheel measures of the worn wheel [mm] against distance [km].

    Four panels from the operator's records (``info``; :func:`railwear.profiles.wheel_measures`
    of each recorded state against the new profile): the flange thickness S_d, the flange
    height S_h, the flange slope q_R and the diameter loss at the tape circle. A state the
    measures could not be taken on (NaN) leaves a gap; an operator that records none (the
    synthetic one) gives empty panels that say so.
    """
    fig = new_figure((9, 6.5))
    axes = fig.subplots(2, 2, squeeze=False).ravel()
    d = np.asarray(r["distance"], dtype=np.float64) / 1e3
    info = r.get("info", {})
    for ax, (key, title, label) in zip(axes, WHEEL_MEASURE_PANELS):
        v = info.get(key)
        v = None if v is None else np.asarray(v, dtype=np.float64).reshape(-1)
        if v is not None and v.shape == d.shape and np.any(np.isfinite(v)):
            ax.plot(d, v * 1e3, "o-", ms=3, gid=key)
            ax.ticklabel_format(axis="y", useOffset=False)
        else:
            no_data(ax, "not recorded by this operator")
        distance_axis(ax, label)
        ax.set_title(title, fontsize=10)
    return finish(fig, suptitle="wheel measures (EN 15313) of the worn wheel over the distance run")


def fig_steps(r, *, ax=None):
    """Accepted step sizes [km] (log scale) and the largest wear per step [mm] (right axis)."""
    fig, ax, owned = figure_axes(ax, (7, 4))
    st = r["steps"]
    h = st.get("h", np.array([]))
    dd = st.get("distance", np.array([]))
    if h.size:
        ax.semilogy(dd / 1e3, h / 1e3, "o-", ms=3, label="step [km]")
        W = r["w"]
        if W.shape[0] >= 2:
            dw = np.max(np.abs(np.diff(W, axis=0)), axis=1) * 1e3
            ax2 = ax.twinx()
            ax2.plot(r["distance"][1:] / 1e3, dw, "r.", ms=4)
            ax2.set_ylabel("max wear per step [mm]", color="r")
        rej = int(np.sum(st.get("rejected", 0)))
        ax.set_title(f"{r['config']['integrator']['method']}: {h.size} steps, {rej} rejected, "
                     f"{int(r['n_evals'][-1]) if r['n_evals'].size else 0} operator evaluations")
    distance_axis(ax, "step size [km]")
    return finish(fig, owned)


def fig_limit_cycles(r):
    """The ensemble members' limit cycles in the phase plane: ydot [m/s] against y [mm].

    From the members' phase windows recorded per state (``info["member_phase"]``: each
    member's last averaging chunk, decimated; :func:`railwear.evolution.phase_window`),
    coloured by the member's attractor (``member_attractor_code``); the first recorded
    state (new profile) thin and grey, the last one (worn) in colour. One panel per load
    case of a collective (``member_case``), else one panel.
    """
    from ..wear import ATTRACTORS
    from .ensemble import _LABELS, COLORS

    info = r.get("info", {})
    ph = info.get("member_phase")
    d = np.asarray(r["distance"], dtype=np.float64)
    if ph is None or np.ndim(ph) != 4 or ph.shape[0] == 0 or not np.any(np.isfinite(ph)):
        fig, ax, _ = figure_axes(None, (6, 5))
        no_data(ax, "no phase windows recorded (a result of an earlier version, or the synthetic operator)")
        return finish(fig)
    ph = np.asarray(ph, dtype=np.float64)
    att = np.asarray(info.get("member_attractor_code", np.zeros(ph.shape[:2])), dtype=np.float64)
    case = np.asarray(info.get("member_case", np.zeros(ph.shape[:2])), dtype=np.float64)
    cases = sorted({int(c) for c in np.nan_to_num(case[-1])})
    names = case_names(r)
    n = len(cases)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig = new_figure((4.6 * ncol + 0.6, 4.0 * nrow + 0.4))
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax, c in zip(axes, cases):
        seen = set()
        for rec, first in ((0, True), (ph.shape[0] - 1, False)):
            for k in np.flatnonzero(case[rec] == c):
                xy = ph[rec, k]
                ok = np.all(np.isfinite(xy), axis=1)
                if not np.any(ok):
                    continue
                if first and rec != ph.shape[0] - 1:
                    ax.plot(1e3 * xy[ok, 0], xy[ok, 1], lw=0.5, color="0.6", alpha=0.8,
                            label=None if "new" in seen else f"{d[0] / 1e3:,.0f} km (all members)")
                    seen.add("new")
                    continue
                a = ATTRACTORS[int(att[rec, k])] if np.isfinite(att[rec, k]) else "tread"
                lab = None if a in seen else f"{d[rec] / 1e3:,.0f} km: {_LABELS[a]}"
                seen.add(a)
                ax.plot(1e3 * xy[ok, 0], xy[ok, 1], lw=0.8, color=COLORS[a], alpha=0.8, label=lab)
                if np.ptp(xy[ok, 0]) < 1e-6:  # a steady member: a point
                    ax.plot(1e3 * xy[ok, 0][-1:], xy[ok, 1][-1:], "o", color=COLORS[a], ms=5)
        K = int(np.sum(case[-1] == c))
        ax.set_title(f"{names.get(c, f'case {c}') if n > 1 else 'members'}: {K} member{'s' if K > 1 else ''}",
                     fontsize=10)
        ax.set_xlabel("lateral shift y [mm]")
        ax.set_ylabel("lateral velocity dy/dt [m/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[n:]:
        ax.set_visible(False)
    return finish(fig, suptitle="limit cycles of the members (last averaging chunk) on the new and the worn "
                                "profile")


def study_figures(r) -> dict:
    """All figures of a study: {file name: Figure} (``wear_profiles.png``, ``power_map.png``, ``wear_map.png``,
    ``conicity.png``, ``contact_positions.png``, ``steps.png``, ``wear_power.png``, and
    ``wheel_measures.png`` where the file records the wheel measures: a wheelset study's
    operator does, the synthetic one has no profile to measure; ``attractor_shares.png`` and
    ``limit_cycles.png`` for a wheelset study; the ``collective_*.png`` of
    :func:`railwear.plots.collective.collective_figures` for a load collective)."""
    figs = {
        "wear_profiles.png": fig_wear_profiles(r),
        "power_map.png": fig_power_map(r),
        "wear_map.png": fig_wear_map(r),
        "conicity.png": fig_conicity(r),
        "contact_positions.png": fig_contact_positions(r),
        "steps.png": fig_steps(r),
        "wear_power.png": fig_wear_power(r),
    }
    if any(p[0] in r.get("info", {}) for p in WHEEL_MEASURE_PANELS):
        figs["wheel_measures.png"] = fig_wheel_measures(r)
    info = r.get("info", {})
    if "share_flange" in info:  # a wheelset study: its attractors and limit cycles (ensemble or one member)
        figs["attractor_shares.png"] = attractor_shares_figure(r)
    if "member_phase" in info:
        figs["limit_cycles.png"] = fig_limit_cycles(r)
    if "case_weight" in info:  # a load collective: figures per case and in total
        from .collective import collective_figures

        figs.update(collective_figures(r))
    return figs


def plot_results(path, outdir=None) -> list:
    """Draw the figures of :func:`study_figures` from a result file (``study.h5``).

    Parameters
    ----------
    path : path-like
        The result file.
    outdir : path-like, optional
        Output folder (default: the result file's folder).

    Returns
    -------
    list of pathlib.Path
        The PNG files written (:data:`DPI` dots per inch).
    """
    from ..study import read_results

    path = pathlib.Path(path)
    out = pathlib.Path(outdir) if outdir is not None else path.parent
    r = read_results(path)
    return [save_figure(fig, out / name, dpi=DPI) for name, fig in study_figures(r).items()]
