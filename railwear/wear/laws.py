"""Wear laws: from frictional power to the normal wear depth rate of the wheel.

Every law maps the *time-mean frictional power per unit area of wheel surface*
``P_w`` [W/m^2] (what :func:`railwear.wear.mean_wear_power` returns: the
patch power integrated along the rolling direction and spread over the
rolling circumference) to the time-mean normal wear depth rate ``dw/dt``
[m/s] of the wheel surface. Only the wheel wears; the rail stays new.

Laws
----
* :class:`EnergyLaw` -- the wear rate is proportional to the dissipated
  energy: ``dw/dt = beta * P_w / rho`` with ``beta`` [kg/J] (mass removed per
  joule of frictional work) and the steel density ``rho`` [kg/m^3]. The volume
  form ``k_V = beta / rho`` [m^3/J] is :attr:`EnergyLaw.volume_coefficient`.
  Being linear in the power, the time mean of the law equals the law of the
  time mean, so it is exact on ``P_w``.
  Default ``beta = 5.3e-9 kg/J``: the slope of the mild regime of the USFD
  wear function below (5.3 ug/(m mm^2) per N/mm^2 = 5.3e-9 kg/J).
* :class:`ArchardKTH` -- Archard's law ``dV/dt = k N v_s / H`` with the wear
  coefficient ``k`` taken from the KTH wear map (Jendel 2002, after
  Olofsson & Telliskivi): four regions of the (contact pressure ``p``,
  sliding velocity ``v_s``) plane.
* :class:`USFDTGamma` -- the University of Sheffield T-gamma wear function
  (Lewis & Dwyer-Joyce 2004; as used by Burstow 2004, Network Rail/RSSB):
  wear rate per metre rolled and per mm^2 of contact area [ug/(m mm^2)] as a
  piecewise linear function of ``T gamma / A`` [N/mm^2].

The KTH and USFD laws are nonlinear and are defined on *patch* quantities
(pressure and sliding velocity, or T gamma per contact area). ``P_w`` does not
carry them, so these two laws are applied to an equivalent nominal contact:
a patch of length ``2a = patch_length`` [m] along the rolling direction and
mean pressure ``pressure`` [Pa]. The patch power density is then
``P_patch = P_w * C / (2a)`` (``C`` the rolling circumference), the local
``T gamma / A = P_patch / V`` and the sliding velocity in the slip zone
``v_s = P_patch / (mu p)``. In the regions where these laws are linear in the
power they reduce exactly to an energy law (the USFD mild regime is the
default energy law). Applied cell by cell inside each patch (``cell_depth_rate``,
used by :mod:`railwear.wear.cellwise` on the patch solutions themselves), every
law takes the local pressure, sliding speed and frictional power density of the
cell instead, and needs no nominal patch.

Sources of the defaults
-----------------------
* Jendel, T. (2002) "Prediction of wheel profile wear -- comparisons with
  field measurements", Wear 253, 89-99; the KTH map of Olofsson & Telliskivi
  (2003, Wear 254, 80-93): k1 = 300-400e-4 for p >= 0.8 H (seizure),
  k2 = 1-10e-4 for v_s < 0.2 m/s, k3 = 30-40e-4 for 0.2 <= v_s <= 0.7 m/s,
  k4 = 1-10e-4 for v_s > 0.7 m/s. The defaults are the mid-points of the
  published ranges. Hardness H = 2.5e9 Pa (a wheel steel of about 255 HB).
* Lewis, R. & Dwyer-Joyce, R.S. (2004) "Wear mechanisms and transitions in
  railway wheel steels", Proc. IMechE J 218, 467-478; Burstow, M.C. (2004)
  "Whole life rail model application and development for RSSB -- development
  of an RCF damage parameter", AEATR-ES-2004-880: R8T wheel steel,
  ``Tg/A < 10.4``: 5.3 Tg/A; ``10.4 <= Tg/A < 77.2``: 55.0;
  ``Tg/A >= 77.2``: 61.9 Tg/A - 4778.7 (Tg/A in N/mm^2, result in
  ug/(m mm^2)). The third line as printed is about 0 at 77.2 (the printed
  break and offset are rounded; the lines meet the plateau at 78.1), so the
  law is evaluated as the monotone envelope: in each region the rate is at
  least the value of the previous region at its upper break.
* Steel density 7800 kg/m^3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..units import positive, quantity

__all__ = ["WearLaw", "EnergyLaw", "ArchardKTH", "USFDTGamma", "make_law", "LAWS", "STEEL_DENSITY", "kernel_law"]

STEEL_DENSITY = 7800.0  # kg/m^3


class WearLaw:
    """Base class: ``depth_rate(P_w, V, circumference) -> dw/dt`` [m/s]."""

    name = "base"
    linear = False

    def depth_rate(self, power, V, circumference):  # pragma: no cover - abstract
        raise NotImplementedError

    def cell_depth_rate(self, pressure, sliding_speed, power_density, V):  # pragma: no cover - abstract
        """Local wear depth rate [m/s] of the wheel surface in patch cells.

        Parameters
        ----------
        pressure : array [Pa]
            Normal pressure of each cell (0 outside the contact).
        sliding_speed : array [m/s]
            Magnitude of the local slip velocity (0 in the stick area).
        power_density : array [W/m^2]
            Local frictional power density ``-(qx sx + qy sy) >= 0``.
        V : float or array [m/s]
            Rolling speed, broadcastable to the cell arrays.
        """
        raise NotImplementedError

    def describe(self) -> dict:
        return {"law": self.name}


@dataclass(frozen=True)
class EnergyLaw(WearLaw):
    """Energy wear law ``dw/dt = beta P_w / rho``.

    Attributes
    ----------
    beta : float
        Mass removed per unit frictional energy [kg/J] (default 5.3e-9).
    density : float
        Density of the wheel steel [kg/m^3] (default 7800).
    """

    beta: float = quantity(5.3e-9, "kg/J", "mass removed per unit frictional energy", positive=True,
                           bounds=(0.0, 1e-6))
    density: float = quantity(STEEL_DENSITY, "kg/m^3", "density of the wheel steel", positive=True,
                              bounds=(1e3, 3e4))
    name = "energy"
    linear = True

    def __post_init__(self):
        positive("beta [kg/J]", self.beta)
        positive("density [kg/m^3]", self.density)

    @property
    def volume_coefficient(self) -> float:
        """``beta / density`` [m^3/J]: volume removed per joule."""
        return self.beta / self.density

    def depth_rate(self, power, V=None, circumference=None):
        """Wear depth rate [m/s] for a mean power density ``power`` [W/m^2]."""
        return np.asarray(power, dtype=np.float64) * (self.beta / self.density)

    def cell_depth_rate(self, pressure, sliding_speed, power_density, V=None):
        """Local depth rate [m/s]: ``beta q.s / rho`` with the cell's power density [W/m^2]
        (``pressure``, ``sliding_speed`` and ``V`` do not enter)."""
        return np.asarray(power_density, dtype=np.float64) * (self.beta / self.density)

    def describe(self):
        return {"law": self.name, "beta": self.beta, "density": self.density}


@dataclass(frozen=True)
class ArchardKTH(WearLaw):
    """Archard's law with the KTH wear map (Jendel 2002), on a nominal patch.

    Attributes
    ----------
    k1, k2, k3, k4 : float
        Dimensionless wear coefficients of the map regions (module docstring).
    hardness : float
        Hardness of the wheel steel H [Pa].
    mu : float
        Friction coefficient [-] (converts power to sliding velocity).
    pressure : float
        Mean contact pressure of the nominal patch [Pa].
    patch_length : float
        Length 2a of the nominal patch along the rolling direction [m].
    v_12, v_23 : float
        Sliding velocities [m/s] bounding the regions (0.2 and 0.7 m/s).
    """

    k1: float = quantity(350e-4, "", "KTH wear coefficient, seizure region (p >= 0.8 H)", positive=True,
                         bounds=(0.0, 1.0))
    k2: float = quantity(5.5e-4, "", "KTH wear coefficient, v_s < v_12", positive=True, bounds=(0.0, 1.0))
    k3: float = quantity(35e-4, "", "KTH wear coefficient, v_12 <= v_s <= v_23", positive=True,
                         bounds=(0.0, 1.0))
    k4: float = quantity(5.5e-4, "", "KTH wear coefficient, v_s > v_23", positive=True, bounds=(0.0, 1.0))
    hardness: float = quantity(2.5e9, "Pa", "hardness of the wheel steel", config_unit="GPa", positive=True,
                               bounds=(1e8, 2e10))
    mu: float = quantity(0.3, "", "friction coefficient (power to sliding velocity)", positive=True,
                         bounds=(0.0, 1.5))
    pressure: float = quantity(1.0e9, "Pa", "mean pressure of the nominal patch", config_unit="MPa",
                               positive=True, bounds=(1e6, 1e10))
    patch_length: float = quantity(0.012, "m", "length 2a of the nominal patch along the rolling direction",
                                   config_unit="mm", positive=True, bounds=(1e-4, 0.1))
    v_12: float = quantity(0.2, "m/s", "sliding velocity between the regions of k2 and k3", positive=True,
                           bounds=(0.0, 100.0))
    v_23: float = quantity(0.7, "m/s", "sliding velocity between the regions of k3 and k4", positive=True,
                           bounds=(0.0, 100.0))
    density: float = quantity(STEEL_DENSITY, "kg/m^3", "density of the wheel steel", positive=True,
                              bounds=(1e3, 3e4))
    name = "archard_kth"

    def __post_init__(self):
        for n in ("k1", "k2", "k3", "k4", "hardness", "mu", "pressure", "patch_length", "v_12", "v_23",
                  "density"):
            positive(n, getattr(self, n))
        if self.v_23 <= self.v_12:
            raise ParameterError("v_23 must be larger than v_12 (region bounds of the KTH map)")

    def coefficient(self, pressure, slip_velocity):
        """Wear coefficient ``k`` [-] of the KTH map at ``pressure`` [Pa], ``slip_velocity`` [m/s]."""
        p = np.asarray(pressure, dtype=np.float64)
        v = np.abs(np.asarray(slip_velocity, dtype=np.float64))
        k = np.where(v < self.v_12, self.k2, np.where(v <= self.v_23, self.k3, self.k4))
        return np.where(p >= 0.8 * self.hardness, self.k1, k)

    def local_depth_rate(self, pressure, slip_velocity):
        """Local depth rate [m/s] in a patch cell: ``k p v_s / H``."""
        p = np.asarray(pressure, dtype=np.float64)
        v = np.abs(np.asarray(slip_velocity, dtype=np.float64))
        return self.coefficient(p, v) * p * v / self.hardness

    def cell_depth_rate(self, pressure, sliding_speed, power_density=None, V=None):
        """Local depth rate [m/s] in patch cells: ``k(p, |s|) p |s| / H`` (Archard's
        ``dV/dt = k N v_s / H`` per unit area), the map's region taken at the cell's own
        pressure and sliding speed; ``power_density`` and ``V`` do not enter."""
        p = np.asarray(pressure, dtype=np.float64)
        if np.any(p < 0.0):
            raise ParameterError("cell pressures must be >= 0 [Pa]")
        return self.local_depth_rate(p, sliding_speed)

    def depth_rate(self, power, V, circumference):
        P = np.asarray(power, dtype=np.float64)
        patch_power = P * (circumference / self.patch_length)
        v_s = patch_power / (self.mu * self.pressure)
        # time-mean: in the patch a fraction 2a / C of the time
        return self.local_depth_rate(self.pressure, v_s) * (self.patch_length / circumference)

    def describe(self):
        return {"law": self.name, "k1": self.k1, "k2": self.k2, "k3": self.k3, "k4": self.k4,
                "hardness": self.hardness, "mu": self.mu, "pressure": self.pressure,
                "patch_length": self.patch_length}


@dataclass(frozen=True)
class USFDTGamma(WearLaw):
    """USFD T-gamma wear function (Burstow 2004, R8T wheel steel), on a nominal patch.

    ``breaks`` [N/mm^2] and ``slopes``/``offsets`` define
    ``rate [ug/(m mm^2)] = slope_i * Tg/A + offset_i`` in region i.
    """

    # the tuples keep the units of the published function (not SI): no unit metadata
    breaks: tuple = quantity((10.4, 77.2), None, "region breaks of T gamma / A [N/mm^2]")
    slopes: tuple = quantity((5.3, 0.0, 61.9), None, "slope of the wear rate in each region [ug/(m N)]")
    offsets: tuple = quantity((0.0, 55.0, -4778.7), None,
                              "offset of the wear rate in each region [ug/(m mm^2)]")
    patch_length: float = quantity(0.012, "m", "length 2a of the nominal patch along the rolling direction",
                                   config_unit="mm", positive=True, bounds=(1e-4, 0.1))
    density: float = quantity(STEEL_DENSITY, "kg/m^3", "density of the wheel steel", positive=True,
                              bounds=(1e3, 3e4))
    name = "usfd"

    def __post_init__(self):
        positive("patch_length", self.patch_length)
        positive("density", self.density)
        if len(self.slopes) != len(self.breaks) + 1 or len(self.offsets) != len(self.slopes):
            raise ParameterError("USFD law needs len(slopes) == len(offsets) == len(breaks) + 1")
        if list(self.breaks) != sorted(self.breaks):
            raise ParameterError("USFD law breaks must be increasing")

    def envelope(self):
        """``(breaks [N/mm^2], slopes, offsets, floors [ug/(m mm^2)])`` of the evaluated function:
        in region i (``breaks[i-1] <= Tg/A < breaks[i]``) the rate is
        ``max(slopes[i] Tg/A + offsets[i], floors[i])``, the floor of region i being the
        largest value of the regions before it at their upper breaks (the monotone envelope)."""
        breaks = np.asarray(self.breaks, dtype=np.float64)
        slopes = np.asarray(self.slopes, dtype=np.float64)
        offs = np.asarray(self.offsets, dtype=np.float64)
        floors = np.concatenate([[0.0], slopes[:-1] * breaks + offs[:-1]])
        floors = np.maximum.accumulate(np.maximum(floors, 0.0))
        return breaks, slopes, offs, floors

    def wear_rate(self, tgamma_per_area):
        """Wear rate [ug/(m mm^2)] for ``Tg/A`` [N/mm^2] (clipped at 0)."""
        x = np.asarray(tgamma_per_area, dtype=np.float64)
        breaks, slopes, offs, floors = self.envelope()
        region = np.searchsorted(breaks, x, side="right")
        rate = slopes[region] * x + offs[region]
        return np.maximum(rate, floors[region])

    def depth_rate(self, power, V, circumference):
        P = np.asarray(power, dtype=np.float64)
        patch_power = P * (circumference / self.patch_length)  # W/m^2 in the patch
        tg = patch_power / V * 1e-6  # N/m^2 -> N/mm^2
        rate = self.wear_rate(tg)  # ug/(m mm^2) = 1e-9 kg / (m 1e-6 m^2) = 1e-3 kg/m^3
        depth_per_metre = rate * 1e-3 / self.density  # m of depth per m rolled, in the patch
        return depth_per_metre * V * (self.patch_length / circumference)

    def cell_depth_rate(self, pressure, sliding_speed, power_density, V):
        """Local depth rate [m/s] in patch cells from the local ``T gamma / A``.

        In a cell the frictional power density is ``q.s = (T gamma / A) V``, so
        ``T gamma / A = power_density / V`` [N/m^2] (1e-6 of it in N/mm^2); the wear
        function gives the mass removed per metre rolled and mm^2 [ug/(m mm^2)],
        times ``V`` per second and over the density a depth rate. ``pressure`` and
        ``sliding_speed`` do not enter.
        """
        Vv = np.asarray(V, dtype=np.float64)
        if not np.all(np.isfinite(Vv)) or np.any(Vv <= 0.0):
            raise ParameterError("the rolling speed V must be > 0 [m/s] for the USFD law")
        tg = np.asarray(power_density, dtype=np.float64) / Vv * 1e-6   # N/mm^2
        rate = self.wear_rate(tg)                                      # ug/(m mm^2) = 1e-3 kg/m^3
        return rate * 1e-3 / self.density * Vv

    def describe(self):
        return {"law": self.name, "breaks": list(self.breaks), "slopes": list(self.slopes),
                "offsets": list(self.offsets), "patch_length": self.patch_length}


def kernel_law(law):
    """``(mode, constants)`` of a wear law for the fused patch kernel (``railwear.kernels.wear.cell_wear``):
    mode 0 for None, 1 energy, 2 Archard/KTH, 3 USFD; the same cell depth rate as
    ``law.cell_depth_rate``."""
    if law is None:
        return 0, np.zeros(1)
    if isinstance(law, EnergyLaw):
        return 1, np.array([law.beta / law.density])
    if isinstance(law, ArchardKTH):
        return 2, np.array([law.k1, law.k2, law.k3, law.k4, law.hardness, law.v_12, law.v_23], dtype=float)
    if isinstance(law, USFDTGamma):
        breaks, slopes, offs, floors = law.envelope()
        return 3, np.concatenate([[breaks.size], breaks, slopes, offs, floors, [law.density]])
    raise ParameterError(f"law must be an EnergyLaw, ArchardKTH or USFDTGamma, got {type(law).__name__}")

LAWS = {"energy": EnergyLaw, "archard_kth": ArchardKTH, "usfd": USFDTGamma}


def make_law(name: str, **params) -> WearLaw:
    """Build a wear law by name (``"energy"``, ``"archard_kth"``, ``"usfd"``)."""
    if name not in LAWS:
        raise ParameterError(f"unknown wear law {name!r}; choose one of {sorted(LAWS)}")
    return LAWS[name](**params)
