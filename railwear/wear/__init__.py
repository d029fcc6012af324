"""Wear of the wheel: frictional power of the contact patches, its time mean over a
run of the wheelset, and the wear laws that turn it into a wear depth rate.

Modules: :mod:`~railwear.wear.power` (power density, strip power, the
conserving mapping onto the wheel profile's arc length; its kernel is
``railwear.kernels.wear``), :mod:`~railwear.wear.mean` (:func:`mean_wear_power`,
:class:`WearPower`), :mod:`~railwear.wear.averaging` (:class:`Averaging`: the settings of a time mean), :mod:`~railwear.wear.collective_mean`
(:func:`mean_wear_powers`: the means of several running conditions in one batched run),
:mod:`~railwear.wear.sampling` (the samples' times, the chunked runs of
an engine and the batched patch solves), :mod:`~railwear.wear.chunks` (the running mean of one
trajectory and the chunked run of many to their means, the wheel's and the rail's),
:mod:`~railwear.wear.ensemble` (initial states of an ensemble and the attractor
of a member) and :mod:`~railwear.wear.laws` (energy, Archard/KTH and USFD T-gamma laws) and :mod:`~railwear.wear.cellwise` (the laws
applied cell by cell in the solved patches, mapped onto the profile). SI units: power densities in W/m^2, strip
power in W/m, wear depth rates in m/s.
"""

from .cellwise import cell_fields, cell_wear_rate, strip_wear_rate, wear_rate_on_profile
from .collective_mean import mean_wear_powers
from .laws import LAWS, STEEL_DENSITY, ArchardKTH, EnergyLaw, USFDTGamma, WearLaw, kernel_law, make_law
from .averaging import ENGINE_RTOL, Averaging
from .mean import (ATTRACTORS, BOGIE_ENSEMBLE_REGION, ENSEMBLE_REGION, FLANGE_ANGLE, FLANGE_SHARE,
                   MOTION_CODES, WHEELS, WearPower, attractor_of, ensemble_states, mean_wear_power)
from .rail import RailWear, rail_passage_sums, rail_wear_per_passage
from .power import (
    accumulate_on_profile,
    accumulate_solution,
    fastsim_on_profile,
    patch_power,
    power_density,
    profile_bins,
    strip_power,
)

__all__ = [
    "power_density", "patch_power", "strip_power", "profile_bins", "accumulate_on_profile",
    "accumulate_solution", "fastsim_on_profile", "kernel_law",
    "mean_wear_power", "mean_wear_powers", "Averaging", "WearPower", "FLANGE_ANGLE", "MOTION_CODES", "ATTRACTORS", "ENSEMBLE_REGION",
    "FLANGE_SHARE", "attractor_of", "ensemble_states", "BOGIE_ENSEMBLE_REGION", "WHEELS", "ENGINE_RTOL",
    "WearLaw", "EnergyLaw", "ArchardKTH", "USFDTGamma", "make_law", "LAWS", "STEEL_DENSITY",
    "cell_fields", "cell_wear_rate", "strip_wear_rate", "wear_rate_on_profile",
    "RailWear", "rail_wear_per_passage", "rail_passage_sums",
]
