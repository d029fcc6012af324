"""Single rigid wheelset after True's model, on the actual (possibly worn) profiles.

Modules: :mod:`~railwear.wheelset.params` (:class:`WheelsetParams`, the creep
law they select), :mod:`~railwear.wheelset.table` (the contact-geometry table
and its lateral grid), :mod:`~railwear.wheelset.model` (:class:`WheelsetModel`),
:mod:`~railwear.wheelset.result` (:class:`SimulationResult`), :mod:`~railwear.wheelset.sweep` (:class:`SweepResult`,
:func:`classify_motion`, critical speed and speed sweeps),
:mod:`~railwear.wheelset.irregular` (the irregular track, a
:class:`railwear.track.TrackInput`, at the wheelset's position; docs/theory/track.md),
:mod:`~railwear.wheelset.batch` (:class:`BatchEngine`). The
time-mean wear power over a run is :func:`railwear.wear.mean_wear_power`.

References: H. True, "Dynamics of a rolling wheelset", Appl. Mech. Rev. 46
(1993); C. Knudsen, R. Feldberg, H. True, "Bifurcations and chaos in a model
of a rolling wheelset", Phil. Trans. R. Soc. A 338 (1992).  Every input
(rolling radii, contact angles, roll, curvatures, two-point contact) comes
from a contact-geometry table of the real wheel and rail profiles.

Frames and conventions (docs/design.md)
---------------------------------------
Track frame: x forward, y lateral to the RIGHT, z DOWN.  Wheel index
w = 0 (left), 1 (right); ``s_w = -1`` (left), ``+1`` (right).  The frame (bogie)
moves at the prescribed forward speed ``V``; the wheelset spins at the
prescribed rate ``Omega = V / r0`` with ``r0`` the load-weighted mean rolling
radius of the centred wheelset (from the geometry), so that the centred
wheelset carries no net longitudinal creep force.  State ``q = (y, psi, ydot, psidot)``: lateral shift
[m] and yaw [rad] (psi > 0 turns the nose to the right).

Each contact ``c`` on wheel ``w`` has, from the geometry table at (y, psi):
rolling radius ``r_c``, contact angle ``delta_c`` (taken as the inclination of
the contact plane to the track plane, roll included; positive when the normal
rises toward the flange), lateral arm ``l_c = s_w (e_t + y_wheel_c)`` from the
wheelset centre (``e_t`` the lateral distance of the tape circle, from the
flange-back spacing of the track set-up), the gap ``g_c`` [m] and the Hertz
curvatures.  The roll angle ``phi(y, psi)`` and its slopes ``phi_y, phi_psi``
come from the same table (``phidot = phi_y ydot + phi_psi psidot``).

Contact frame: (x, t_c, z_c) right-handed, t_c the lateral tangent of the
contact plane (along +y for delta = 0), z_c the contact normal pointing from
the wheel into the rail (along +z for delta = 0).  Right wheel:
``t = (0, cos d, -sin d)``, ``z_c = (0, sin d, cos d)``; left wheel:
``t = (0, cos d, sin d)``, ``z_c = (0, -sin d, cos d)``.

Kinematic creepages (wheel relative to rail, divided by V; Kalker's sign
convention, ``Fx = -G c^2 C11 xi``)::

    xi_c  = (V - Omega r_c - l_c psidot) / V
    eta_c = (ydot - r_c phidot - Omega r_c psi) / (V cos delta_c)
    phi_c = (psidot cos delta_c - s_w Omega sin delta_c) / V

``eta`` is the lateral velocity of the wheel material at the contact point
projected on the contact plane under the no-penetration constraint
(``v . n = 0`` gives ``v . t = v_y / cos delta``); the small term
``psidot x_c`` (contact point ahead of the axle) is neglected.

Normal forces ("half-pipe"): each wheel carries the vertical load ``Q``
(quasi-static, no vertical inertia).  When a wheel has several contacts (tread
+ flange, with gaps ``g_c``), the load is shared by a common vertical
elastic approach ``D`` of the wheel: contact ``c`` is compressed by
``(D - g_c)_+ cos delta_c`` along its normal and carries, by Hertz's law,
``N_c = K_c [(D - g_c)_+ cos delta_c]^(3/2)`` with ``K_c`` from the Hertz
solution of its curvatures; ``D`` solves ``sum_c N_c cos delta_c = Q``
(Newton, convex monotone function).  ``Q_c = N_c cos delta_c`` is the vertical
share of contact c.  The creep forces are evaluated with these ``N_c`` and the
Hertz semi-axes ``a_c, b_c`` (``a, b`` proportional to ``N^(1/3)``).  Vertical
equilibrium of each contact including the vertical component of the lateral
creep force then sets the reported normal force
``N_c' = (Q_c - s_w Fy_c sin delta_c) / cos delta_c``, and the lateral force of
contact c on the wheelset becomes
``Fy_c cos delta_c - s_w N_c' sin delta_c = Fy_c / cos delta_c - s_w Q_c tan delta_c``.

Equations of motion (virtual power consistent with the creepages above)::

    m ydot' = sum_c [Fy_c (1 - r_c phi_y) / cos d_c - s_w Q_c tan d_c]
              - k_yt y - c_yt ydot + F_flange(y) - gyro I_y Omega phi_y psidot
    I_z psidot' = sum_c [-l_c Fx_c + Mz_c cos d_c - Fy_c r_c phi_psi / cos d_c]
              - k_psi psi - c_psi psidot + gyro I_y Omega phi_y ydot

with ``k_yt = 2 k_y`` (two primary lateral springs), ``k_psi = 2 k_x d^2``
(two longitudinal springs at lateral arm ``d``), optional dampers, True's
optional dead-band flange spring ``F_flange = -k0 (|y| - delta0)_+ sign(y)``,
and the optional gyroscopic coupling of the spinning axle (``gyro``): the
spin angular momentum ``-I_y Omega`` along the rolled and yawed axle gives
the yaw moment ``+I_y Omega phidot`` and the roll moment ``-I_y Omega psidot``;
the roll moment, carried by the roll constraint ``phi(y, psi)``, adds
``-I_y Omega psidot (phi_y, phi_psi)`` to the generalised forces, so the
coupling reduces to the skew-symmetric (workless) pair above (the classic
``I_y V lambda / (r0 e)`` terms of the linear wheelset model).

Power balance: with the dissipated creep power
``P_diss = -V sum_c (Fx xi + Fy eta + Mz phi) >= 0``, the identity
``P_diss = P_drive - (ydot Q_y + psidot Q_psi)`` holds at every instant, where
``Q_y, Q_psi`` are the creep parts of the generalised forces above and

    P_drive = V F_pull + Omega T_axle,
    F_pull = -sum_c Fx_c            (the frame's pull on the wheelset),
    T_axle = sum_c [r_c Fx_c + psi r_c Fy_c / cos d_c + s_w Mz_c sin d_c]

is the power delivered by the frame that imposes the forward speed ``V`` and
the spin ``Omega`` (traction power).  Over one period of steady hunting the
suspension, inertia and (conservative) normal-force terms integrate to zero,
so the frame's work equals the dissipated creep energy.

Creep laws: ``"she"`` (Kalker's linear theory saturated with the
Shen-Hedrick-Elkins cubic, True's choice), ``"fastsim"`` (the FASTSIM
``CreepTable``), ``"exact"`` (a ``CreepTable`` built with the exact solver), or
any callable ``law(a, b, N, creepage) -> (Fx, Fy, Mz)`` (arrays (n,),
creepage (n, 3)).
"""

from .model import WheelsetModel
from .result import SimulationResult
from .sweep import SweepResult, classify_motion
from .irregular import check_track
from .params import GRAVITY, Curve, WheelsetParams, check_curve, check_speed, check_state
from .table import MAX_TABLE_NODES
from .batch import BatchEngine, BatchSimulationResult, batch_engine

__all__ = [
    "MAX_TABLE_NODES", "Curve", "check_curve", "GRAVITY",
    "WheelsetParams",
    "WheelsetModel",
    "SimulationResult",
    "SweepResult",
    "classify_motion",
    "check_speed",
    "check_state",
    "BatchEngine",
    "BatchSimulationResult",
    "batch_engine",
    "check_track",
]
from .bogie import N_BOGIE_STATE, BogieModel, BogieParams, BogieSimulationResult, check_bogie_state  # noqa: E402
from .bogie_batch import BogieBatchEngine, BogieBatchResult, bogie_batch_engine  # noqa: E402

__all__ += ["BogieModel", "BogieParams", "BogieSimulationResult", "BogieBatchEngine", "BogieBatchResult",
            "N_BOGIE_STATE", "check_bogie_state",
            "bogie_batch_engine"]
