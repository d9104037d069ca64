"""The filters, found by name in one table: :data:`FILTERS`.

Each filter is a frozen dataclass of its own parameters with ``problems()`` (what is wrong with
them, one message per problem starting with the key) and ``analyse()``. ``run_window``, the
``assimilate`` and ``cycle`` steps, the CLI's ``--method`` and the Lorenz-96 twin all look
filters up here, so a new filter is one class and one line of :data:`auvplan.choices.FILTERS`
(docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from auvplan import choices
from auvplan.contracts import JITTER_MAX, OBS_ERROR_RANGE
from auvplan.da.letkf import letkf_analysis
from auvplan.da.localize import Taper
from auvplan.da.observe import ObsModel
from auvplan.da.particle import RESAMPLERS, lpf_analysis, pf_analysis
from auvplan.errors import ConfigError
from auvplan.schema import number_problems


@dataclass(frozen=True)
class Filter:
    """What every filter has: the observation error standard deviation ``obs_error`` (°C) it assumes, and the
    inflation a world with model error needs (:mod:`auvplan.da.inflation`): ``rtps``, the weight of the relaxation of
    the analysis spread to the prior spread (0: none), and ``adaptive_inflation``, a multiplicative prior inflation
    estimated from the window's innovations."""

    obs_error: float = 0.1
    rtps: float = dataclasses.field(default=0.0, kw_only=True)
    adaptive_inflation: bool = dataclasses.field(default=True, kw_only=True)  # chosen on tuning oceans 1000–1001 (docs/assimilation.md)
    #: localised filters set this: ``analyse`` then receives the taper of :meth:`radii`
    localised: ClassVar[bool] = False

    def problems(self) -> list[str]:
        """One message per invalid parameter, each starting with its key."""
        wrong = [] if np.isfinite(self.rtps) and 0 <= self.rtps <= 1 else [f"rtps: must be between 0 and 1, got {self.rtps}"]
        return number_problems(self.obs_error, "obs_error", *OBS_ERROR_RANGE) + wrong

    def radii(self) -> tuple[float, float] | None:
        """Horizontal (km) and vertical (m) localisation radii, or None for a global filter."""
        return None

    @property
    def obs_model(self) -> ObsModel:
        """The observation model the filter assumes (its R); a twin experiment simulates samples with the same one."""
        return ObsModel(self.obs_error)

    def variances(self, p: int) -> np.ndarray:
        """``(p,)`` observation error variances, °C²."""
        return self.obs_model.variances(p)

    def analyse(self, X: np.ndarray, HX: np.ndarray, y: np.ndarray, taper: Taper | None, rng: np.random.Generator,
                client=None) -> tuple[np.ndarray, float]:
        """Analysis ``(N, n)`` of the background ``X`` ``(N, n)`` given the members at the observations ``HX`` ``(N, p)``
        and the values ``y`` ``(p,)``, and its effective sample size. ``taper``: the localisation (localised filters)."""
        raise NotImplementedError


@dataclass(frozen=True)
class ParticleFilter(Filter):
    """Bootstrap SIR over the whole state: ``jitter`` (prior spreads of noise), ``resampling`` scheme."""

    jitter: float = 0.1
    resampling: str = "systematic"

    def problems(self) -> list[str]:
        wrong = [] if self.resampling in RESAMPLERS else [f"resampling: must be one of {', '.join(RESAMPLERS)}, got '{self.resampling}'"]
        return super().problems() + number_problems(self.jitter, "jitter", 0.0, JITTER_MAX) + wrong

    def analyse(self, X, HX, y, taper, rng, client=None):
        return pf_analysis(X, HX, y, self.variances(y.size), rng, self.resampling, self.jitter)


@dataclass(frozen=True)
class LocalFilter(Filter):
    """A filter localised by Gaspari–Cohn tapers reaching zero at ``localization_km`` and ``localization_m``."""

    localization_km: float = 50.0
    localization_m: float = 100.0
    localised: ClassVar[bool] = True

    def problems(self) -> list[str]:
        return super().problems() + _positive(self, "localization_km") + _positive(self, "localization_m")

    def radii(self) -> tuple[float, float]:
        return self.localization_km, self.localization_m


@dataclass(frozen=True)
class LocalParticleFilter(LocalFilter):
    """Localised PF (Penny & Miyoshi 2016) with ``jitter`` (local prior spreads); ESS: mean over the reached points."""

    jitter: float = 0.1

    def problems(self) -> list[str]:
        return super().problems() + number_problems(self.jitter, "jitter", 0.0, JITTER_MAX)

    def analyse(self, X, HX, y, taper, rng, client=None):
        analysis, local = lpf_analysis(X, HX, y, self.variances(y.size), taper, rng, self.jitter, client)
        return analysis, float(local[taper.points].mean()) if taper.points.size else float(X.shape[0])


@dataclass(frozen=True)
class Letkf(LocalFilter):
    """LETKF (Hunt et al. 2007), R-localised, with multiplicative ``inflation``; ESS: N."""

    inflation: float = 1.0

    def problems(self) -> list[str]:
        high = " and at most 100 (beyond, the SVD of the analysis fails)" if self.inflation > 100 else ""
        low = [] if 1 <= self.inflation <= 100 else [f"inflation: must be >= 1{high}, got {self.inflation}"]
        return super().problems() + low

    def analyse(self, X, HX, y, taper, rng, client=None):
        return letkf_analysis(X, HX, y, self.variances(y.size), taper, self.inflation, client), float(X.shape[0])


FILTERS: dict[str, type[Filter]] = {name: choices.imported(path) for name, path in choices.FILTERS.items()}


def name_of(method: Filter) -> str:
    """The table's name of a filter."""
    return next(name for name, cls in FILTERS.items() if type(method) is cls)


def make_filter(name: str, where: str = "method", **options) -> Filter:
    """The filter called ``name`` with ``options``; one it does not have is an error naming it (``where``: the context)."""
    if name not in FILTERS:
        raise ConfigError(f"{where}: unknown filter '{name}' (known: {', '.join(FILTERS)})")
    cls = FILTERS[name]
    keys = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(options) - set(keys))
    if unknown:
        raise ConfigError(f"{where}: {unknown[0]}: not a parameter of filter '{name}' (its parameters: {', '.join(keys)})")
    return cls(**options)


def _positive(config, key: str) -> list[str]:
    value = getattr(config, key)
    return [] if np.isfinite(value) and value > 0 else [f"{key}: must be a positive number, got {value}"]
