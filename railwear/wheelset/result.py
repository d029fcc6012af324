"""The arrays of a simulated trajectory: :class:`TrajectoryArrays` and the wheelset's
:class:`SimulationResult` (the scalar SciPy path's and, with a leading trajectory axis, the
batched engine's :class:`~railwear.wheelset.BatchSimulationResult` build on it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrajectoryArrays", "SimulationResult"]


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
