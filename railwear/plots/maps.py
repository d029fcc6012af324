"""The maps of a wear study over its life (distance against the profile's arc length): the
time-mean frictional power density (:func:`fig_power_map`) and the wear depth (:func:`fig_wear_map`);
:mod:`railwear.plots.study` and :mod:`railwear.plots.collective` (each case's power map) draw them."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm, Normalize

from .base import distance_axis, figure_axes, finish, no_data

__all__ = ["fig_power_map", "fig_wear_map", "POWER_MAP_LOG_RANGE"]


#: Ratio of the largest to the median of the recorded states' peak power above which
#: :func:`fig_power_map` draws a logarithmic colour scale.
POWER_MAP_LOG_RANGE = 30.0


def fig_power_map(r, *, ax=None):
    """Time-mean frictional power density [W/m^2] over distance [km] and arc length [mm].

    The colour scale is clipped at the 99th percentile of the positive values
    (arrow on the colour bar), so that a few short spikes (contact-point
    jumps) do not hide the distribution. Where the states' peaks span more than
    :data:`POWER_MAP_LOG_RANGE` (a wheel that runs in: the early flange contact
    outshines the later life), the scale is logarithmic over three decades below
    that clip (less, and zero, in the lowest colour). ``ax``: draw into this axis.
    """
    fig, ax, owned = figure_axes(ax, (8, 5))
    s = r["s"] * 1e3
    d = r["distance"] / 1e3
    P = r["power"]
    if P.size and np.any(np.isfinite(P)) and len(d) >= 2:
        # cell edges between the recorded distances (each record is the power at that state)
        de = np.concatenate([[d[0]], 0.5 * (d[1:] + d[:-1]), [d[-1]]])
        se = np.concatenate([[s[0]], 0.5 * (s[1:] + s[:-1]), [s[-1]]])
        Pn = np.nan_to_num(P)
        pos = Pn[Pn > 0]
        vmax = float(np.percentile(pos, 99.0)) if pos.size else 1.0
        peaks = Pn.max(axis=1)
        peaks = peaks[peaks > 0]
        log = peaks.size >= 2 and peaks.max() > POWER_MAP_LOG_RANGE * np.median(peaks)
        lo = vmax * 1e-3 if log else 0.0
        norm = (LogNorm if log else Normalize)(vmin=lo, vmax=vmax)
        m = ax.pcolormesh(de, se, np.maximum(Pn, lo).T, shading="flat", cmap="inferno", norm=norm)
        fig.colorbar(m, ax=ax, extend="both" if log else "max",
                     label=f"mean frictional power density [W/m$^2$] (max {Pn.max():.3g}"
                           f"{', log scale' if log else ''})")
    else:
        no_data(ax, "no power recorded")
    distance_axis(ax, "arc length s on the wheel profile [mm]", grid=False)
    ax.set_title("power of dissipated energy along the profile over the wheel's life")
    return finish(fig, owned)


def fig_wear_map(r, *, ax=None):
    """The wheel's wear map: the normal wear depth [mm] over distance [km] and arc length [mm]
    (the wear of each recorded state; ``ax``: draw into this axis)."""
    fig, ax, owned = figure_axes(ax, (8, 5))
    s = r["s"] * 1e3
    d = r["distance"] / 1e3
    W = np.asarray(r["w"], float) * 1e3
    if W.ndim == 2 and len(d) >= 2 and np.nanmax(W) > 0:
        de = np.concatenate([[d[0]], 0.5 * (d[1:] + d[:-1]), [d[-1]]])
        se = np.concatenate([[s[0]], 0.5 * (s[1:] + s[:-1]), [s[-1]]])
        m = ax.pcolormesh(de, se, np.nan_to_num(W).T, shading="flat", cmap="magma_r", vmin=0.0)
        fig.colorbar(m, ax=ax, label="wear depth [mm]")
    else:
        no_data(ax, "no wear recorded")
    distance_axis(ax, "arc length s on the wheel profile [mm]", grid=False)
    ax.set_title("wheel wear map: wear depth along the profile over the wheel's life")
    return finish(fig, owned)
