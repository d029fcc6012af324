"""What every figure module shares: figures built without pyplot, atomic saving, and the axes of a
study's figures over the distance run.

The figure functions of :mod:`railwear.plots` build :class:`matplotlib.figure.Figure`
objects directly. They never touch pyplot's global state nor select a backend
(``matplotlib.use``), so a caller's backend (a notebook's inline plots, an
interactive window) stays as it is; :func:`save_figure` renders a figure to a
file without any backend.
"""

from __future__ import annotations

import io
import pathlib

import numpy as np
from matplotlib.figure import Figure

from ..study import atomic_write_bytes

__all__ = ["new_figure", "figure_axes", "finish", "save_figure"]


def new_figure(figsize) -> Figure:
    """A new figure of ``figsize`` (width, height) [inch] at matplotlib's default resolution."""
    return Figure(figsize=figsize)


def figure_axes(ax, figsize):
    """The figure and axis to draw into.

    Parameters
    ----------
    ax : matplotlib.axes.Axes or None
        The caller's axis, or None for a new figure of ``figsize`` [inch] with one axis.
    figsize : tuple of float
        Size (width, height) [inch] of the new figure.

    Returns
    -------
    fig : Figure
        ``ax.figure``, or the new figure.
    ax : Axes
    owned : bool
        True for a new figure (the figure function lays it out; a caller's
        figure is left to the caller).
    """
    if ax is not None:
        return ax.figure, ax, False
    fig = new_figure(figsize)
    return fig, fig.add_subplot(), True


def finish(fig, owned=True, suptitle=None) -> Figure:
    """Optional suptitle and a tight layout of a figure the figure function owns; returns ``fig``."""
    if owned:
        if suptitle is not None:
            fig.suptitle(suptitle)
        fig.tight_layout()
    return fig


def save_figure(fig, path, *, dpi=120, format=None) -> pathlib.Path:
    """Write a figure to ``path`` atomically (temporary file + rename); returns the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (drawn with any backend, or none).
    path : str or path-like
        Output file; missing parent folders are created. An existing file is
        replaced only once the new one is complete.
    dpi : float
        Resolution [dots per inch] (each figure module states the resolution of
        its figures as ``DPI``).
    format : str, optional
        File format (default: from the suffix of ``path``, else PNG).
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = format or (path.suffix[1:].lower() if path.suffix else "png")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())
    return path


def spread_indices(n, k) -> list:
    """Up to ``k`` indices spread evenly over ``range(n)`` (first and last included): the
    recorded states a figure draws."""
    return sorted(set(np.linspace(0, n - 1, min(n, k)).round().astype(int).tolist()))


def point_normals(y, z):
    """(n_y, n_z): unit normals of a profile's points (y, z) (n,): the tangent (dy, dz) along the
    point order (``np.gradient``) turned by +90 degrees, (-dz, dy) / |t|."""
    ty, tz = np.gradient(np.asarray(y, float)), np.gradient(np.asarray(z, float))
    tn = np.hypot(ty, tz)
    return -tz / tn, ty / tn


def distance_axis(ax, ylabel=None, grid=True):
    """x axis: the distance run [km]; optional y label and grid."""
    ax.set_xlabel("distance run [km]")
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if grid:
        ax.grid(alpha=0.3)


def no_data(ax, text):
    """Write ``text`` in the middle of an axis that has nothing to draw."""
    ax.text(0.5, 0.5, text, ha="center", transform=ax.transAxes)


def case_names(r) -> dict:
    """{case index: name} of a collective's result file (empty without ``[[case]]``)."""
    return {i: str(c.get("name", f"case {i}")) for i, c in enumerate(r.get("config", {}).get("case", []) or [])}
