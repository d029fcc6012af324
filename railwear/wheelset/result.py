"""The arrays of a simulated trajectory: :class:`TrajectoryArrays`, the wheelset's
:class:`SimulationResult` and the bogie's :class:`BogieSimulationResult` (the scalar SciPy path's and, with a leading trajectory axis, the
batched engine's :class:`~railwear.wheelset.BatchSimulationResult` build on it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["TrajectoryArrays", "SimulationResult", "BogieSimulationResult", "CONTACT_FIELDS"]

#: the per-wheelset contact fields of a result (the names of SimulationResult / BatchSimulationResult)
CONTACT_FIELDS = ("valid", "creepages", "normal_force", "creep_force", "s_wheel", "y_wheel", "angle", "radius",
                  "a", "b", "roll", "P_diss", "P_drive", "s_rail")


@dataclass(frozen=True, eq=False)
class TrajectoryArrays:
    """The arrays of one simulated trajectory at its output times (their shapes and units:
    :class:`SimulationResult` for a wheelset, :class:`~railwear.wheelset.BogieSimulationResult`
    for a bogie, whose contact fields carry a leading wheelset axis)."""

    V: float
    t: np.ndarray
    states: np.ndarray
    valid: np.ndarray
    creepages: np.ndarray
    normal_force: np.ndarray
    creep_force: np.ndarray
    s_wheel: np.ndarray
    y_wheel: np.ndarray
    angle: np.ndarray
    radius: np.ndarray
    a: np.ndarray
    b: np.ndarray
    roll: np.ndarray
    P_diss: np.ndarray
    P_drive: np.ndarray
    status: str = ""
    nfev: int = 0
    s_rail: np.ndarray | None = None

    @property
    def final_state(self):
        """The state at the last output time."""
        return self.states[-1].copy()


@dataclass(frozen=True, eq=False)
class SimulationResult(TrajectoryArrays):
    """A wheelset trajectory.

    Attributes
    ----------
    V : forward speed [m/s]
    t : (n_t,) time [s]
    states : (n_t, 4) (y [m], psi [rad], ydot [m/s], psidot [rad/s])
    valid : (n_t, 2, K) bool, contact exists
    creepages : (n_t, 2, K, 3) (xi [-], eta [-], phi [rad/m]); 0 where invalid
    normal_force : (n_t, 2, K) N_c' [N] (incl. the vertical component of the creep force)
    creep_force : (n_t, 2, K, 3) (Fx [N], Fy [N], Mz [N m]) in the contact frame, on the wheel
    s_wheel : (n_t, 2, K) contact position on the wheel profile (arc length) [m]
    y_wheel : (n_t, 2, K) lateral contact coordinate on the wheel profile [m]
    angle : (n_t, 2, K) contact angle [rad]
    radius : (n_t, 2, K) rolling radius [m]
    a, b : (n_t, 2, K) Hertz semi-axes [m]
    roll : (n_t,) roll angle [rad]
    P_diss : (n_t,) dissipated creep power [W]
    P_drive : (n_t,) power delivered by the frame (pull at V and axle torque at Omega) [W]
    status : solve_ivp status message
    nfev : number of right-hand-side evaluations
    s_rail : (n_t, 2, K) contact position on the rail profile (arc length) [m]
    """

    @property
    def y(self):
        return self.states[:, 0]

    @property
    def psi(self):
        return self.states[:, 1]


@dataclass(frozen=True, eq=False)
class BogieSimulationResult(TrajectoryArrays):
    """A bogie trajectory.

    Attributes
    ----------
    V : forward speed [m/s]
    t : (n_t,) time [s]
    states : (n_t, 12) per wheelset (y [m], psi [rad], ydot [m/s], psidot [rad/s]), leading then
        trailing, then the frame's (y, psi, ydot, psidot); wheelset coordinates relative to the
        track at the wheelset, the frame's relative to the track at the bogie centre
    valid, creepages, normal_force, creep_force, s_wheel, y_wheel, angle, radius, a, b :
        (2, n_t, 2, K[, 3]) the contact fields of :class:`~railwear.wheelset.SimulationResult`
        with a leading wheelset axis (0 leading, 1 trailing)
    roll, P_diss, P_drive : (2, n_t) per wheelset [rad, W, W]
    status : solve_ivp status message
    nfev : right-hand-side evaluations
    s_rail : (2, n_t, 2, K) contact positions on the rail profile (arc length) [m]
    """

    @property
    def y(self):
        """(2, n_t) lateral shifts of the wheelsets [m]."""
        return self.states[:, 0:8:4].T

    @property
    def psi(self):
        """(2, n_t) yaw angles of the wheelsets from the local radial direction [rad]."""
        return self.states[:, 1:8:4].T

    @property
    def angle_of_attack(self):
        """(n_t,) angle of attack of the leading wheelset [rad]: its yaw from the track's tangent."""
        return self.states[:, 1].copy()

    @property
    def frame(self):
        """(n_t, 4) the frame's (y, psi, ydot, psidot)."""
        return self.states[:, 8:12]

    def wheelset(self, i) -> SimulationResult:
        """Wheelset i (0 leading, 1 trailing) as a :class:`~railwear.wheelset.SimulationResult`."""
        i = int(i)
        if i not in (0, 1):
            raise ParameterError(f"wheelset index must be 0 (leading) or 1 (trailing), got {i}")
        return SimulationResult(V=self.V, t=self.t, states=self.states[:, 4 * i:4 * i + 4],
                                **{f: getattr(self, f)[i] for f in CONTACT_FIELDS}, status=self.status,
                                nfev=self.nfev)
