"""Elastic constants of the contacting bodies (one definition of the default steel).

Both bodies (wheel and rail) are taken as the same isotropic, linear elastic
material unless a caller passes other constants. The shear modulus is derived
from Young's modulus and Poisson's ratio, ``G = E / (2 (1 + nu))``, so that the
three constants cannot disagree.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from ..errors import ParameterError
from ..units import positive

__all__ = ["Material", "STEEL", "elastic_constants"]


@dataclass(frozen=True)
class Material:
    """An isotropic, linear elastic material.

    Attributes
    ----------
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson's ratio [-].

    Raises
    ------
    ParameterError
        E not finite and > 0, or nu outside [0, 0.5).
    """

    E: float
    nu: float

    def __post_init__(self):
        positive("Young's modulus E", self.E, "Pa")
        if not (isinstance(self.nu, numbers.Real) and 0.0 <= self.nu < 0.5):
            raise ParameterError(f"Poisson's ratio nu must lie in [0, 0.5) (got {self.nu!r})")

    @property
    def G(self) -> float:
        """Shear modulus ``E / (2 (1 + nu))`` [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))


#: Rail and wheel steel: E = 210 GPa, nu = 0.28 (G = 82.03125 GPa).
STEEL = Material(E=2.1e11, nu=0.28)


def elastic_constants(G=None, nu=None, material=STEEL):
    """``(G, nu)`` with ``None`` replaced by the material's value.

    Parameters
    ----------
    G : float or array, optional
        Shear modulus [Pa]; ``None``: ``material.G``.
    nu : float or array, optional
        Poisson's ratio [-]; ``None``: ``material.nu``.
    material : Material
        The material whose constants fill in the missing ones (default :data:`STEEL`).
    """
    return (material.G if G is None else G), (material.nu if nu is None else nu)
