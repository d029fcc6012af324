"""Track irregularities: a spectrum, a wavelength band, and realisations from a seed.

:class:`Irregularities` names a published one-sided PSD
(:mod:`railwear.track.spectra`) and the band of wavelengths realised;
:meth:`Irregularities.realise` draws a realisation on a uniform grid along
the track from an integer seed and returns a :class:`TrackInput`.

Realisation (``docs/theory/track.md``): the track is one period of a
periodic Gaussian process built by an inverse real FFT. On the FFT period
P = N_fft dx (N_fft a power of two, P >= max(length, 16 wavelength_max))
the wavenumbers Ω_k = 2πk/P carry cosine and sine coefficients (a_k, b_k)
with variance p_k each, p_k the integral of the PSD over the k-th cell
[Ω_k - ΔΩ/2, Ω_k + ΔΩ/2] clipped to the band (Simpson's rule), so the
expected variance of the track is the integral of the PSD over the band.
``amplitudes="gaussian"`` (the default) draws a_k, b_k ~ N(0, p_k): the track
is exactly a sample of a stationary Gaussian process; ``"fixed"`` gives every
cosine the amplitude sqrt(2 p_k) and a uniform random phase (the classical
spectral representation; Gaussian only in the limit of many cosines, and the
variance over a period equals the band integral exactly).

Reproducibility: the random numbers come from numpy's
``Generator(PCG64(SeedSequence(seed, spawn_key=(i,))))``, one stream per
component (``i`` its index in :data:`railwear.track.spectra.COMPONENTS`), in
float64 on the host, so a component does not depend on which other
components are realised and no device takes part: a device reads the host's
arrays. The same seed, length, dx, spectrum and band give a bit-identical
track in one installation; across platforms the PCG64 stream is the same and
the FFT and the elementary functions agree to rounding (~1e-15 relative).

The random numbers are drawn mode by mode, so tracks that share the FFT
period P sample one continuous track: a shorter length (within the same P)
gives a prefix of the longer track, and halving dx (which doubles N_fft and
keeps P) gives the same track at twice the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..units import positive, quantity
from .spectra import COMPONENTS, SPECTRA, spectrum_components, spectrum_psd

__all__ = ["Irregularities", "TrackInput", "ERRI_CONTACT_BASE"]

#: Lateral distance [m] between the rails' contact points used by ERRI B176 (2b, b = 0.75 m);
#: the default base that turns the cross-level height difference into an angle.
ERRI_CONTACT_BASE = 1.5

_PERIODS_MIN = 16          # the FFT period holds at least this many of the longest wavelengths
_NFFT_MAX = 2 ** 27        # largest FFT grid accepted (1 GiB per float64 component)
_AMPLITUDES = ("gaussian", "fixed")


@dataclass(frozen=True)
class Irregularities:
    """A track-irregularity spectrum and the band of wavelengths to realise.

    Attributes
    ----------
    spectrum : str
        Name of the one-sided PSD: ``"erri-low"``, ``"erri-high"`` (ERRI B176)
        or ``"fra-1"`` ... ``"fra-6"`` (FRA track classes); see
        :mod:`railwear.track.spectra` for the formulas and their sources.
    wavelength_min, wavelength_max : float
        The band realised [m] (default 3-150 m: the D1-D3 wavelength ranges
        of EN 13848 for the longitudinal level, the range that matters for
        vehicle dynamics on high-speed lines).
    components : tuple of str
        The components realised (default ``("alignment", "cross_level")``);
        also ``"gauge"`` (ERRI only) and ``"vertical"``.

    Examples
    --------
    >>> irr = Irregularities.erri("low")
    >>> track = irr.realise(length=1000.0, dx=0.25, seed=1)
    >>> track.alignment.shape
    (4001,)
    """

    spectrum: str = quantity("erri-low", None, "irregularity spectrum (one-sided PSD)", choices=tuple(SPECTRA))
    wavelength_min: float = quantity(3.0, "m", "shortest irregularity wavelength realised", positive=True)
    wavelength_max: float = quantity(150.0, "m", "longest irregularity wavelength realised", positive=True)
    components: tuple = quantity(("alignment", "cross_level"), None, "irregularity components realised")

    def __post_init__(self):
        if self.spectrum not in SPECTRA:
            raise ParameterError(f"unknown irregularity spectrum {self.spectrum!r}; choose one of {sorted(SPECTRA)}")
        lo = positive("wavelength_min [m]", self.wavelength_min)
        hi = positive("wavelength_max [m]", self.wavelength_max)
        if not lo < hi:
            raise ParameterError(f"wavelength_min ({lo} m) must be smaller than wavelength_max ({hi} m)")
        object.__setattr__(self, "wavelength_min", lo)
        object.__setattr__(self, "wavelength_max", hi)
        comps = (self.components,) if isinstance(self.components, str) else tuple(self.components)
        if not comps:
            raise ParameterError("components must name at least one irregularity component")
        available = spectrum_components(self.spectrum)
        for c in comps:
            if c not in COMPONENTS:
                raise ParameterError(f"unknown irregularity component {c!r}; choose from {COMPONENTS}")
            if c not in available:
                raise ParameterError(f"the {self.title} spectrum defines no {c!r} component; it defines {available}")
        if len(set(comps)) != len(comps):
            raise ParameterError(f"components {comps} names a component twice")
        object.__setattr__(self, "components", comps)

    # -- constructors -------------------------------------------------------

    @classmethod
    def erri(cls, level: str = "low", **kwargs) -> "Irregularities":
        """The ERRI B176 spectra at ``level`` ``"low"`` or ``"high"``; ``kwargs`` set the other fields."""
        if level not in ("low", "high"):
            raise ParameterError(f"unknown ERRI B176 level {level!r}; choose 'low' or 'high'")
        return cls(spectrum=f"erri-{level}", **kwargs)

    @classmethod
    def fra(cls, class_: int = 5, **kwargs) -> "Irregularities":
        """The FRA spectra of track class ``class_`` (1-6, 6 the best); ``kwargs`` set the other fields."""
        if isinstance(class_, bool) or not isinstance(class_, (int, np.integer)) or not 1 <= int(class_) <= 6:
            raise ParameterError(f"unknown FRA track class {class_!r}; choose an integer 1 ... 6")
        return cls(spectrum=f"fra-{int(class_)}", **kwargs)

    # -- the spectrum -------------------------------------------------------

    @property
    def title(self) -> str:
        """Readable name of the spectrum, e.g. ``"ERRI B176 low level"``."""
        return SPECTRA[self.spectrum]["title"]

    @property
    def omega_band(self) -> tuple:
        """The band as angular wavenumbers (2π/wavelength_max, 2π/wavelength_min) [rad/m]."""
        return (2.0 * math.pi / self.wavelength_max, 2.0 * math.pi / self.wavelength_min)

    def psd(self, omega, component: str = "alignment") -> np.ndarray:
        """One-sided PSD S(Ω) [m²/(rad/m)] of ``component`` at angular wavenumbers ``omega`` [rad/m].

        The full published spectrum (not cut to the band). The cross-level is
        the height difference of the rails; the variance of a component is
        ∫ S(Ω) dΩ over Ω > 0.
        """
        return spectrum_psd(self.spectrum, component, omega)

    def variance(self, component: str = "alignment") -> float:
        """Variance [m²] of ``component`` over the band: ∫ S(Ω) dΩ from 2π/λ_max to 2π/λ_min."""
        from scipy.integrate import quad

        lo, hi = self.omega_band
        val, _ = quad(lambda w: float(self.psd(w, component)), lo, hi, limit=400, epsabs=0.0, epsrel=1e-12)
        return float(val)

    def std(self, component: str = "alignment") -> float:
        """Standard deviation [m] of ``component`` over the band."""
        return math.sqrt(self.variance(component))

    # -- realisation --------------------------------------------------------

    def realise(self, length: float, dx: float, seed: int, *, amplitudes: str = "gaussian") -> "TrackInput":
        """A realisation on the grid x_j = j dx, j = 0 ... floor(length/dx).

        Parameters
        ----------
        length : float
            Length of track [m] (> 0, at least ``dx``).
        dx : float
            Grid step [m] (> 0); the band's shortest wavelength must exceed
            2 dx (the Nyquist wavelength). For interpolating the track between
            samples, dx <= wavelength_min / 8 keeps the cubic interpolation
            error below 1e-4 of the shortest wave's amplitude.
        seed : int
            Non-negative integer seed.
        amplitudes : {"gaussian", "fixed"}
            Gaussian Fourier coefficients (an exact Gaussian process, default)
            or fixed amplitudes with random phases (see the module docstring).

        Returns
        -------
        TrackInput
        """
        length = positive("length [m]", length)
        dx = positive("dx [m]", dx)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
            raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
        if amplitudes not in _AMPLITUDES:
            raise ParameterError(f"unknown amplitudes {amplitudes!r}; choose one of {_AMPLITUDES}")
        if length < dx:
            raise ParameterError(f"length ({length} m) must be at least dx ({dx} m)")
        if not self.wavelength_min > 2.0 * dx:
            raise ParameterError(f"the band is outside the sampled range: wavelength_min ({self.wavelength_min} m) "
                                 f"must exceed 2 dx = {2.0 * dx} m, the shortest wavelength the grid resolves; "
                                 f"decrease dx or increase wavelength_min")
        n, n_fft = self._grid(length, dx)
        if n_fft > _NFFT_MAX:
            raise ParameterError(f"the realisation needs {n_fft} grid points (length {length} m, dx {dx} m, "
                                 f"wavelength_max {self.wavelength_max} m); increase dx or shorten the track")
        powers = self._cell_powers(n_fft, dx)
        out = {}
        for comp in self.components:
            out[comp] = self._draw(comp, powers[comp], n_fft, n, int(seed), amplitudes)
        x = dx * np.arange(n, dtype=np.float64)
        return TrackInput(x=x, dx=dx, period=n_fft * dx, seed=int(seed), spectrum=self.spectrum,
                          band=(self.wavelength_min, self.wavelength_max), amplitudes=amplitudes, **out)

    def mode_powers(self, length: float, dx: float, component: str = "alignment"):
        """The realisation's wavenumbers Ω_k [rad/m] and mode variances p_k [m²] (see :meth:`realise`).

        Σ p_k is the band integral of the PSD; the variance of a track over
        one FFT period is Σ (a_k² + b_k²)/2, of mean Σ p_k.
        """
        length = positive("length [m]", length)
        dx = positive("dx [m]", dx)
        _, n_fft = self._grid(length, dx)
        p = self._cell_powers(n_fft, dx, (component,))[component]
        k = np.arange(1, n_fft // 2)
        return 2.0 * math.pi * k / (n_fft * dx), p

    def _grid(self, length: float, dx: float) -> tuple:
        """Number of samples n and FFT size (a power of two >= n and >= 16 wavelength_max / dx)."""
        n = int(math.floor(length / dx * (1.0 + 1e-12))) + 1
        need = max(n, int(math.ceil(_PERIODS_MIN * self.wavelength_max / dx)))
        return n, 1 << max(int(math.ceil(math.log2(need))), 1)

    def _cell_powers(self, n_fft: int, dx: float, components=None) -> dict:
        """PSD integrated over each FFT cell, clipped to the band (k = 1 ... n_fft/2 - 1)."""
        d_omega = 2.0 * math.pi / (n_fft * dx)
        k = np.arange(1, n_fft // 2, dtype=np.float64)
        lo_edge = (k - 0.5) * d_omega
        hi_edge = (k + 0.5) * d_omega
        hi_edge[-1] = math.pi / dx                      # the last cell reaches the Nyquist wavenumber
        w_lo, w_hi = self.omega_band
        a = np.maximum(lo_edge, w_lo)
        b = np.minimum(hi_edge, w_hi)
        inside = b > a
        out = {}
        for comp in (components or self.components):
            p = np.zeros(k.size)
            if inside.any():
                aa, bb = a[inside], b[inside]
                mid = 0.5 * (aa + bb)
                p[inside] = (bb - aa) / 6.0 * (self.psd(aa, comp) + 4.0 * self.psd(mid, comp) + self.psd(bb, comp))
            out[comp] = p
        return out

    @staticmethod
    def _draw(comp: str, p: np.ndarray, n_fft: int, n: int, seed: int, amplitudes: str) -> np.ndarray:
        ss = np.random.SeedSequence(entropy=seed, spawn_key=(COMPONENTS.index(comp),))
        rng = np.random.Generator(np.random.PCG64(ss))
        m = p.size
        if amplitudes == "gaussian":
            z = rng.standard_normal((m, 2))            # mode by mode: a prefix of the modes keeps its numbers
            s = np.sqrt(p)
            a = s * z[:, 0]
            b = s * z[:, 1]
        else:
            amp = np.sqrt(2.0 * p)
            phi = (2.0 * math.pi) * rng.random(m)
            a = amp * np.cos(phi)
            b = -amp * np.sin(phi)
        coef = np.zeros(n_fft // 2 + 1, dtype=np.complex128)
        coef[1:-1] = (0.5 * n_fft) * (a - 1j * b)      # irfft -> sum_k a_k cos(Ω_k x) + b_k sin(Ω_k x)
        y = np.fft.irfft(coef, n=n_fft)
        return np.ascontiguousarray(y[:n])


@dataclass(frozen=True, eq=False)
class TrackInput:
    """A realised track: irregularities sampled on a uniform grid (SI units).

    Attributes
    ----------
    x : numpy.ndarray
        Distance along the track [m], x_j = j dx.
    alignment : numpy.ndarray or None
        Lateral displacement of the track centre line [m], positive to the
        right (+y); the mean of the two rails' lateral positions.
    cross_level : numpy.ndarray or None
        Height of the left rail above the right rail [m]: positive lowers the
        right rail, a positive roll of the track (``docs/design.md``).
    gauge : numpy.ndarray or None
        Deviation from the nominal gauge [m], positive wider: the left rail
        moves by -gauge/2, the right one by +gauge/2 in y.
    vertical : numpy.ndarray or None
        Vertical displacement of the track centre line [m], positive down
        (+z).
    dx, period : float
        Grid step and FFT period P [m] (the track repeats with period P).
    seed : int
    spectrum : str
    band : tuple
        (wavelength_min, wavelength_max) realised [m].
    amplitudes : str

    A component not realised is None.
    """

    x: np.ndarray
    dx: float
    period: float
    seed: int
    spectrum: str
    band: tuple
    amplitudes: str = "gaussian"
    alignment: np.ndarray | None = None
    cross_level: np.ndarray | None = None
    gauge: np.ndarray | None = None
    vertical: np.ndarray | None = None
    _splines: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        x = np.asarray(self.x, dtype=np.float64)
        if x.ndim != 1 or x.size < 2:
            raise ParameterError(f"TrackInput.x must be a 1-d grid of at least 2 distances [m], got shape {x.shape}")
        dx = positive("TrackInput.dx [m]", self.dx)
        if not np.all(np.isfinite(x)) or abs(x[0]) > 1e-9 * dx or \
                np.max(np.abs(x - dx * np.arange(x.size))) > 1e-6 * dx:
            raise ParameterError("TrackInput.x must be the uniform grid x_j = j dx starting at 0 m")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "dx", dx)
        for c in COMPONENTS:
            v = getattr(self, c)
            if v is None:
                continue
            v = np.asarray(v, dtype=np.float64)
            if v.shape != x.shape:
                raise ParameterError(f"TrackInput.{c} must have the shape of x {x.shape}, got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ParameterError(f"TrackInput.{c} must be finite [m]; sample {int(np.flatnonzero(~np.isfinite(v))[0])} "
                                     "is not")
            object.__setattr__(self, c, v)

    @classmethod
    def from_samples(cls, dx, *, alignment=None, cross_level=None, gauge=None, vertical=None) -> "TrackInput":
        """A track from given samples on the grid x_j = j dx [m] (measured or prescribed
        irregularities; signs as the attributes). At least one component; all of one length
        (>= 4 samples, for the cubic interpolation). Raises :class:`ParameterError` naming
        the argument for a wrong shape, a non-finite sample or a bad ``dx``."""
        dx = positive("dx [m]", dx)
        comps = dict(alignment=alignment, cross_level=cross_level, gauge=gauge, vertical=vertical)
        given = {}
        for name, v in comps.items():
            if v is None:
                continue
            try:
                a = np.array(v, dtype=np.float64)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} must be an array of samples [m], got {v!r}") from None
            if a.ndim != 1 or a.size < 4:
                raise ParameterError(f"{name} must be a 1-d array of at least 4 samples [m], got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ParameterError(f"{name} must be finite [m]; sample {int(np.flatnonzero(~np.isfinite(a))[0])} "
                                     "is not")
            given[name] = a
        if not given:
            raise ParameterError("from_samples needs at least one of alignment, cross_level, gauge, vertical")
        sizes = {a.size for a in given.values()}
        if len(sizes) != 1:
            raise ParameterError(f"the components have different lengths {sorted(sizes)}; give one sample per "
                                 "grid point for each")
        n = sizes.pop()
        return cls(x=dx * np.arange(n, dtype=np.float64), dx=dx, period=math.inf, seed=-1, spectrum="samples",
                   band=(2.0 * dx, math.inf), **given)

    def coefficients(self, component: str, scale: float = 1.0) -> np.ndarray:
        """Cubic-spline coefficients of ``component`` times ``scale``, (n - 1, 4): on the cell
        [x_j, x_j+1] the track is ((c0 u + c1) u + c2) u + c3 with u = x - x_j [m] (the
        spline of :meth:`at`: C2-continuous, not-a-knot ends)."""
        return np.ascontiguousarray(self._spline(component).c.T * float(scale))

    @property
    def length(self) -> float:
        """Length [m] of the sampled track (x[-1])."""
        return float(self.x[-1])

    @property
    def components(self) -> tuple:
        """Names of the realised components."""
        return tuple(c for c in COMPONENTS if getattr(self, c) is not None)

    def cross_level_angle(self, base: float = ERRI_CONTACT_BASE) -> np.ndarray:
        """The cross-level as a roll angle [rad]: cross_level / base.

        ``base`` is the lateral distance [m] between the rails' contact points
        (default 1.5 m, ERRI B176's 2b); positive lowers the right rail.
        """
        base = positive("base [m]", base)
        return self._component("cross_level") / base

    def at(self, x, component: str | None = None, *, derivative: int = 0):
        """The track at distances ``x`` [m], by cubic-spline interpolation of the samples.

        Parameters
        ----------
        x : array_like
            Distances along the track [m], within [0, length].
        component : str, optional
            One realised component; None gives a dict of all of them.
        derivative : {0, 1, 2}
            The value [m], its slope d/dx [-] or its curvature d²/dx² [1/m].

        Returns
        -------
        numpy.ndarray or dict of numpy.ndarray
        """
        if derivative not in (0, 1, 2):
            raise ParameterError(f"derivative must be 0, 1 or 2, got {derivative!r}")
        xq = np.asarray(x, dtype=np.float64)
        if not np.all(np.isfinite(xq)):
            raise ParameterError("x must be finite [m]")
        tol = 1e-9 * max(1.0, self.length)
        if xq.size and (xq.min() < -tol or xq.max() > self.length + tol):
            raise ParameterError(f"x must lie within the realised track [0, {self.length}] m; "
                                 f"got [{xq.min()}, {xq.max()}] m (realise a longer track)")
        if component is None:
            return {c: self._spline(c)(xq, derivative) for c in self.components}
        return self._spline(component)(xq, derivative)

    def _component(self, component: str) -> np.ndarray:
        if component not in COMPONENTS:
            raise ParameterError(f"unknown irregularity component {component!r}; choose from {COMPONENTS}")
        v = getattr(self, component)
        if v is None:
            raise ParameterError(f"the component {component!r} was not realised; realised: {self.components} "
                                 f"(set Irregularities(components=...))")
        return v

    def _spline(self, component: str):
        sp = self._splines.get(component)
        if sp is None:
            y = self._component(component)
            if y.size < 4:
                raise ParameterError("interpolation needs at least 4 samples; realise a longer track or use a "
                                     "smaller dx")
            from scipy.interpolate import CubicSpline

            sp = CubicSpline(self.x, y)
            self._splines[component] = sp
        return sp
