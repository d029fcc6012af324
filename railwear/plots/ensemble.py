"""Figures of an ensemble of wheelset trajectories (:func:`railwear.wear.mean_wear_power`
with ``ensemble=K``).

* :func:`ensemble_phase_figure` — the members' limit cycles in the phase
  plane (lateral velocity against lateral shift), coloured by attractor;
* :func:`attractor_shares_figure` — the share of the members on each
  attractor over the wheel's life, from a study's result file
  (:func:`railwear.study.read_results`; ``history/info/share_*``).
"""

from __future__ import annotations

import numpy as np

from ..wear import ATTRACTORS
from .base import figure_axes, finish

__all__ = ["ensemble_phase_figure", "attractor_shares_figure"]

#: One colour per attractor (centred, tread hunting, flange hunting).
COLORS = {"centred": "C2", "tread": "C0", "flange": "C3"}
_LABELS = {"centred": "centred", "tread": "tread hunting", "flange": "flange hunting"}


def ensemble_phase_figure(wear_power, *, ax=None):
    """The members' last chunk in the phase plane, ydot [m/s] against y [mm], by attractor.

    Parameters
    ----------
    wear_power : WearPower
        The result of :func:`railwear.wear.mean_wear_power` (its ``phase`` and
        ``attractor``; one trajectory draws one member).
    ax : Axes, optional
        Draw into this axis.
    """
    fig, ax, owned = figure_axes(ax, (6, 5))
    phase = getattr(wear_power, "phase", None)
    att = getattr(wear_power, "attractor", None)
    if phase is None or att is None or np.size(phase) == 0:
        ax.text(0.5, 0.5, "no phase data (not a mean_wear_power result)", ha="center", va="center",
                transform=ax.transAxes)
        return finish(fig, owned)
    seen = set()
    for k in range(phase.shape[0]):
        name = ATTRACTORS[int(att[k])]
        ok = np.all(np.isfinite(phase[k]), axis=1)
        lab = None if name in seen else f"{_LABELS[name]} ({100 * wear_power.shares.get(name, 0):.0f} %)"
        seen.add(name)
        ax.plot(1e3 * phase[k, ok, 0], phase[k, ok, 1], lw=0.6, alpha=0.7, color=COLORS[name], label=lab)
    K = phase.shape[0]
    ax.set_xlabel("lateral shift y [mm]")
    ax.set_ylabel("lateral velocity dy/dt [m/s]")
    ax.set_title(f"{K} member{'s' if K > 1 else ''} at V = {wear_power.V:.1f} m/s (last chunk of each)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return finish(fig, owned)


def attractor_shares_figure(results, *, ax=None):
    """Share of the ensemble's members on each attractor against the running distance [km].

    Each recorded state's shares are drawn over the step that follows it (a step plot):
    the shares are counts of members, known at the states only, and a line between two
    states would draw intermediate shares that no ensemble had.

    Parameters
    ----------
    results : dict
        Contents of a result file (:func:`railwear.study.read_results`). Without
        the shares (a study of one trajectory, or of an earlier version) the
        figure says so instead of failing.
    ax : Axes, optional
        Draw into this axis.
    """
    fig, ax, owned = figure_axes(ax, (7, 4))
    info = results.get("info") or {}
    d = np.asarray(results.get("distance", []), dtype=float)
    keys = [f"share_{name}" for name in ATTRACTORS]
    if not all(k in info for k in keys) or d.size == 0:
        ax.text(0.5, 0.5, "no attractor shares in this result file", ha="center", va="center",
                transform=ax.transAxes)
        return finish(fig, owned)
    S = np.array([np.asarray(info[k], dtype=float).ravel()[:d.size] for k in keys])
    ok = np.all(np.isfinite(S), axis=0)
    if not np.any(ok):
        ax.text(0.5, 0.5, "no attractor shares recorded", ha="center", va="center", transform=ax.transAxes)
        return finish(fig, owned)
    x = d[ok] / 1e3
    ax.stackplot(x, 100 * S[:, ok], labels=[_LABELS[n] for n in ATTRACTORS],
                 colors=[COLORS[n] for n in ATTRACTORS], alpha=0.8, step="post")
    ens = np.asarray(info.get("ensemble", [np.nan]), dtype=float).ravel()
    k = int(np.nanmax(ens)) if np.any(np.isfinite(ens)) else 0
    ax.set_xlabel("running distance [km]")
    ax.set_ylabel("share of the members [%]")
    ax.set_ylim(0, 100)
    ax.set_title(f"attractors of the ensemble ({k} members)" if k > 0 else "attractor of the trajectory")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(alpha=0.3)
    return finish(fig, owned)
