"""Wheelset-dynamics figures: the hunting wheelset, its phase plot, the bifurcation diagram.

The hunting and phase figures also take a bogie's run
(:class:`railwear.wheelset.BogieSimulationResult`): they draw both its wheelsets,
labelled "leading wheelset" and "trailing wheelset" (:data:`BOGIE_WHEELSETS`).

Each function returns a :class:`matplotlib.figure.Figure` (save it with
:func:`railwear.plots.save_figure`, at :data:`DPI`). The hunting and phase
figures (Figs. 9-10) draw a run after its transient (``t_transient``): the
motion the time mean of the wear power is taken over, with the samples in
flange contact marked (:func:`flange_contact`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .base import figure_axes, finish, new_figure

__all__ = ["plot_hunting", "plot_phase", "plot_bifurcation", "flange_contact", "FLANGE_ANGLE", "DPI",
           "BOGIE_WHEELSETS"]

#: resolution of the wheelset figures [dots per inch]
DPI = 120

#: contact angle [rad] above which a loaded contact counts as flange contact (34 deg: the
#: S1002 flange root starts near 0.3 rad, its flank reaches 1.22 rad; the threshold of
#: WheelsetModel.speed_sweep and of the wear stage's flange fraction)
FLANGE_ANGLE = 0.6

_SIDES = ("left", "right")
_MARK = (dict(marker="v", color="C2"), dict(marker="^", color="C3"))


def flange_contact(result, flange_angle=FLANGE_ANGLE):
    """Samples of a run in flange contact: (n_t, 2) bool, per wheel (0 left, 1 right).

    A wheel is in flange contact where one of its contacts is valid, carries a
    positive normal force and has a contact angle above ``flange_angle`` [rad].
    A result without contact data (no ``angle``) gives all False.
    """
    angle = getattr(result, "angle", None)
    if angle is None:
        return np.zeros((np.size(result.t), 2), dtype=bool)
    if not 0.0 < flange_angle < math.pi / 2:
        raise ParameterError(f"flange_angle must lie in (0, pi/2) rad, got {flange_angle!r}")
    loaded = np.asarray(result.valid, bool) & (np.asarray(result.normal_force) > 0.0)
    return np.any(loaded & (np.asarray(angle) > flange_angle), axis=-1)


def _largest_angle(result):
    """Largest contact angle [rad] of the loaded contacts of each wheel, (n_t, 2) (NaN where none)."""
    loaded = np.asarray(result.valid, bool) & (np.asarray(result.normal_force) > 0.0)
    a = np.where(loaded, np.asarray(result.angle), -np.inf).max(axis=-1)
    return np.where(np.isfinite(a), a, np.nan)


def _after(result, t_transient):
    """Mask of the samples at t >= the transient's end (all when ``t_transient`` is None)."""
    t = np.asarray(result.t)
    if t_transient is None:
        return np.ones(t.shape, bool)
    if not (np.isfinite(t_transient) and t_transient >= 0.0):
        raise ParameterError(f"t_transient must be a time >= 0 s, got {t_transient!r}")
    m = t >= t_transient - 1e-12
    if not np.any(m):
        raise ParameterError(f"the run ends at t = {t[-1]:.4g} s, before the transient of {t_transient:g} s; "
                             "run longer or give a shorter transient")
    return m


#: the wheelsets of a bogie run, as the figures label them (index 0 leading, 1 trailing)
BOGIE_WHEELSETS = ("leading wheelset", "trailing wheelset")


def _bodies(result):
    """[(label, run)]: the wheelsets of a run, each as a wheelset run. A bogie's run
    (:class:`railwear.wheelset.BogieSimulationResult`: ``y`` of shape (2, n_t)) gives its
    leading and trailing wheelset, labelled (:data:`BOGIE_WHEELSETS`); a wheelset's run itself,
    unlabelled."""
    if np.ndim(result.y) == 2 and callable(getattr(result, "wheelset", None)):
        return [(name, result.wheelset(i)) for i, name in enumerate(BOGIE_WHEELSETS)]
    return [(None, result)]


def _mark_label(body, w):
    """Label and gid of the flange-contact marks of wheel ``w`` (0 left, 1 right) of ``body``."""
    if body is None:
        return f"flange contact, {_SIDES[w]} wheel", f"flange-{_SIDES[w]}"
    return f"flange contact, {body}, {_SIDES[w]} wheel", f"flange-{body.split()[0]}-{_SIDES[w]}"


def _window_text(result, m, t_transient):
    t = np.asarray(result.t)[m]
    if t_transient is None:
        return f"t = {t[0]:.3g}-{t[-1]:.3g} s"
    return f"after a {t_transient:g} s transient, t = {t[0]:.3g}-{t[-1]:.3g} s"


def plot_hunting(result, *, t_transient=None, flange_angle=FLANGE_ANGLE):
    """Fig. 9: lateral shift y(t) [mm], yaw psi(t) [mrad] and the largest loaded contact
    angle of each wheel [deg] of a :class:`railwear.wheelset.SimulationResult` over time [s].

    Parameters
    ----------
    result : SimulationResult or BogieSimulationResult
        The run (any object with ``t``, ``y``, ``psi``, ``V``; the contact panel
        and the flange marks need ``angle``, ``valid`` and ``normal_force``). A bogie's
        run draws both its wheelsets, labelled "leading wheelset" and "trailing wheelset".
    t_transient : float, optional
        Only the samples at t >= ``t_transient`` [s] are drawn (the motion the mean
        is taken over); default: the whole run.
    flange_angle : float
        Contact angle [rad] above which a loaded contact is flange contact (marked).
    """
    m = _after(result, t_transient)
    bodies = _bodies(result)
    has_contacts = getattr(bodies[0][1], "angle", None) is not None
    fig = new_figure((8, 7 if has_contacts else 5))
    ax = fig.subplots(3 if has_contacts else 2, 1, sharex=True)
    t = np.asarray(result.t)[m]
    any_flange = False
    for k, (body, run) in enumerate(bodies):
        y, psi = np.asarray(run.y)[m], np.asarray(run.psi)[m]
        ls = "-" if k == 0 else "--"
        ax[0].plot(t, 1e3 * y, lw=1, ls=ls, color="C0" if body is None else f"C{k}",
                   label="lateral shift" if body is None else body)
        ax[1].plot(t, 1e3 * psi, lw=1, ls=ls, color="C1" if body is None else f"C{k}",
                   label="_yaw" if body is None else body)
        if not has_contacts:
            continue
        fl = flange_contact(run, flange_angle)[m]
        any_flange = any_flange or bool(np.any(fl))
        for w in (0, 1):
            if np.any(fl[:, w]):
                label, gid = _mark_label(body, w)
                ax[0].plot(t[fl[:, w]], 1e3 * y[fl[:, w]], ls="none", ms=3, **_MARK[w], label=label, gid=gid)
        amax = _largest_angle(run)[m]
        for w in (0, 1):
            ax[2].plot(t, np.degrees(amax[:, w]), lw=1, ls=ls, color=_MARK[w]["color"],
                       label=f"{_SIDES[w]} wheel" if body is None else f"{body}, {_SIDES[w]} wheel")
    ax[0].set_ylabel("lateral shift y [mm]")
    ax[1].set_ylabel("yaw psi [mrad]")
    if len(bodies) > 1:
        ax[1].legend(fontsize=7, loc="upper right")
    if has_contacts:
        ax[2].axhline(math.degrees(flange_angle), color="k", ls=":", lw=1,
                      label=f"flange contact above {math.degrees(flange_angle):.0f}°")
        ax[2].set_ylabel("largest loaded\ncontact angle [deg]")
        ax[2].legend(fontsize=7, loc="upper right", ncol=3 if len(bodies) == 1 else 2)
        if not any_flange:
            ax[0].plot([], [], ls="none", label=f"no flange contact (contact angle ≤ {math.degrees(flange_angle):.0f}°)")
        ax[0].legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, frameon=False,
                     borderaxespad=0.2)
    ax[-1].set_xlabel("time t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    what = "wheelset hunting" if len(bodies) == 1 else "bogie hunting (leading and trailing wheelset)"
    return finish(fig, suptitle=f"{what} at V = {result.V:.1f} m/s ({_window_text(result, m, t_transient)})")


def plot_phase(result, *, last=None, t_transient=None, flange_angle=FLANGE_ANGLE, ax=None):
    """Fig. 10: phase plot, yaw psi [mrad] against lateral shift y [mm] of a run.

    Parameters
    ----------
    result : SimulationResult or BogieSimulationResult
        The run (``t``, ``y``, ``psi``, ``V``; flange marks need ``angle``,
        ``valid``, ``normal_force``). A bogie's run draws the trajectories of both its
        wheelsets, labelled "leading wheelset" and "trailing wheelset".
    last : float, optional
        Only the last ``last`` [s] of the run.
    t_transient : float, optional
        Only the samples at t >= ``t_transient`` [s] (the limit cycle the mean is
        taken over); with ``last`` both apply.
    flange_angle : float
        Contact angle [rad] above which a loaded contact is flange contact (marked).
    ax : Axes, optional
        Draw into this axis.
    """
    fig, ax, owned = figure_axes(ax, (6, 5))
    t = np.asarray(result.t)
    m = _after(result, t_transient)
    if last is not None:
        m &= t >= t[-1] - last
    bodies = _bodies(result)
    contacts, any_flange = False, False
    for k, (body, run) in enumerate(bodies):
        y, psi = 1e3 * np.asarray(run.y)[m], 1e3 * np.asarray(run.psi)[m]
        ax.plot(y, psi, lw=0.8, color=f"C{k}", label="trajectory" if body is None else body)
        if getattr(run, "angle", None) is not None:
            contacts = True
            fl = flange_contact(run, flange_angle)[m]
            any_flange = any_flange or bool(np.any(fl))
            for w in (0, 1):
                if np.any(fl[:, w]):
                    label, gid = _mark_label(body, w)
                    ax.plot(y[fl[:, w]], psi[fl[:, w]], ls="none", ms=3, **_MARK[w], label=label, gid=gid)
    if contacts:
        if not any_flange:
            ax.plot([], [], ls="none", label=f"no flange contact (angle ≤ {math.degrees(flange_angle):.0f}°)")
        ax.legend(fontsize=7, loc="upper right")
    elif len(bodies) > 1:
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel("lateral shift y [mm]")
    ax.set_ylabel("yaw psi [mrad]")
    what = "phase plot" if len(bodies) == 1 else "phase plot, leading and trailing wheelset"
    ax.set_title(f"{what}, V = {result.V:.1f} m/s\n({_window_text(result, m, t_transient)})", fontsize=10)
    ax.grid(alpha=0.3)
    return finish(fig, owned)


def plot_bifurcation(sweep, *, ax=None):
    """Lateral amplitude [mm] against speed [m/s] of a :class:`railwear.wheelset.SweepResult`
    (up and down branches, the linear and nonlinear critical speeds when known)."""
    fig, ax, owned = figure_axes(ax, (7, 5))
    for direc, mk, lab in ((1, "o-", "speed up"), (-1, "s--", "speed down")):
        m = sweep.direction == direc
        if np.any(m):
            ax.plot(sweep.V[m], 1e3 * sweep.amplitude_y[m], mk, ms=4, label=lab)
    if sweep.linear_critical_speed is not None:
        ax.axvline(sweep.linear_critical_speed, color="k", ls=":", label="linear critical speed")
    if sweep.nonlinear_critical_speed is not None:
        ax.axvline(sweep.nonlinear_critical_speed, color="r", ls=":", label="nonlinear critical speed")
    ax.set_xlabel("speed V [m/s]")
    ax.set_ylabel("lateral amplitude [mm]")
    ax.set_title("bifurcation diagram")
    ax.grid(alpha=0.3)
    ax.legend()
    return finish(fig, owned)
