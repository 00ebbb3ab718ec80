"""Goniometric measurements: geometry, values, uncertainties, channels and metadata (docs/conventions.md section 4)."""

from __future__ import annotations

import copy
import dataclasses
import functools
import warnings
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import TypeVar

import numpy as np

from .._terms._geometry import Geometry

QUANTITIES = ("brdf", "intensity")
ANGLE_TOLERANCE = 0.01  # degrees: files that store radians to 6 decimals put the mirror azimuth at 180.00002


class MeasurementError(ValueError):
    """A measurement file or array that cannot be used; the message names the file, line and column."""


class MeasurementWarning(UserWarning):
    """Something worth knowing about a measurement that does not stop it being used."""


def unit_vectors(theta_deg, phi_deg) -> np.ndarray:
    """(..., 3) unit vectors (sin t cos p, sin t sin p, cos t) in NumPy: host-side geometry without a JAX
    computation (the models use brdffit._terms._geometry.direction)."""
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack(np.broadcast_arrays(np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)), axis=-1)


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of the 2-D ``a`` in lexicographic order and each row's index into them: what
    ``np.unique(a, axis=0, return_inverse=True)`` returns, by one lexsort of the columns (numpy sorts the rows as
    records: on a 31-channel file's 44 609 x 4 angles 69 ms, against 7 ms here)."""
    a = np.asarray(a)
    order = np.lexsort(a.T[::-1])
    ordered = a[order]
    new = np.ones(len(a), dtype=bool)
    np.any(ordered[1:] != ordered[:-1], axis=1, out=new[1:])
    inverse = np.empty(len(a), dtype=np.intp)
    inverse[order] = np.cumsum(new) - 1
    return ordered[new], inverse


def _near(angle: np.ndarray, target: float) -> np.ndarray:
    return np.abs(angle - target) <= ANGLE_TOLERANCE


def _frozen(a, dtype=np.float64) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


_ANGLES = frozenset({"theta_i", "phi_i", "theta_o", "phi_o"})
T = TypeVar("T")


@dataclasses.dataclass(frozen=True, eq=False)
class Measurements:
    """Samples of reflectance at (theta_i, phi_i, theta_o, phi_o) in degrees.

    ``value`` is the quantity that was read (``quantity``: 'brdf' in 1/sr, or
    'intensity' = brdf cos(theta_i)), so a round trip loses nothing; it may be
    zero or negative (an instrument's clamped or dark-subtracted noise); ``brdf``
    and ``intensity`` convert. ``sigma`` is the 1-sigma absolute uncertainty of
    ``value`` (or None), ``channel`` a label per sample (or None). Arrays are
    read-only; :meth:`replace` makes a changed copy.
    """

    theta_i: np.ndarray
    phi_i: np.ndarray
    theta_o: np.ndarray
    phi_o: np.ndarray
    value: np.ndarray
    quantity: str = "brdf"
    sigma: np.ndarray | None = None
    channel: np.ndarray | None = None
    metadata: Mapping[str, str] = dataclasses.field(default_factory=dict)
    source: str = "<memory>"

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        for k in ("theta_i", "phi_i", "theta_o", "phi_o", "value"):
            set_(k, _frozen(getattr(self, k)).reshape(-1))
        n = self.value.size
        for k in ("theta_i", "phi_i", "theta_o", "phi_o"):
            if getattr(self, k).size != n:
                raise MeasurementError(f"{self.source}: {k} has {getattr(self, k).size} entries, value has {n}")
        if self.sigma is not None:
            set_("sigma", _frozen(self.sigma).reshape(-1))
        if self.channel is not None:
            set_("channel", _frozen(np.asarray(self.channel, dtype=str), dtype=object).reshape(-1))
        if self.quantity not in QUANTITIES:
            raise MeasurementError(f"{self.source}: quantity must be 'brdf' or 'intensity', not {self.quantity!r}")
        set_("metadata", MappingProxyType(dict(self.metadata)))
        self._validate_values()

    def _validate_values(self):
        checks = [
            (~np.isfinite(self.value), self.quantity, "is not finite"),
            (~((self.theta_i >= 0) & (self.theta_i < 90)), "theta_i", "is outside [0, 90)"),
            (~((self.theta_o >= 0) & (self.theta_o < 90)), "theta_o", "is outside [0, 90)"),
            (~(np.abs(self.phi_i) <= 360), "phi_i", "is outside [-360, 360]"),
            (~(np.abs(self.phi_o) <= 360), "phi_o", "is outside [-360, 360]"),
        ]
        if self.sigma is not None:
            checks.append((~(self.sigma > 0) | ~np.isfinite(self.sigma), "sigma", "is not a positive number"))
        for bad, column, what in checks:
            if np.any(bad):
                i = int(np.argmax(bad))
                raise MeasurementError(f"{self.source}: sample {i}: {column} {what}")

    # --- derived quantities -------------------------------------------------
    def __len__(self) -> int:
        return int(self.value.size)

    @property
    def n_samples(self) -> int:
        return len(self)

    @property
    def cos_theta_i(self) -> np.ndarray:
        """cos(theta_i) as the models compute it (accurate near 90 degrees)."""
        rad, comp = np.radians(self.theta_i), np.radians(90.0 - self.theta_i)
        return np.where(self.theta_i <= 45.0, np.cos(rad), np.sin(comp))

    @property
    def cos_theta_o(self) -> np.ndarray:
        """cos(theta_o), as sin(90 - theta_o): accurate near grazing."""
        return np.sin(np.radians(90.0 - self.theta_o))

    @property
    def brdf(self) -> np.ndarray:
        return self.value if self.quantity == "brdf" else self.value / self.cos_theta_i

    @property
    def intensity(self) -> np.ndarray:
        return self.value if self.quantity == "intensity" else self.value * self.cos_theta_i

    def sigma_of(self, quantity: str) -> np.ndarray | None:
        """sigma converted to 'brdf' or 'intensity' units."""
        if self.sigma is None or quantity == self.quantity:
            return self.sigma
        c = self.cos_theta_i
        return self.sigma / c if quantity == "brdf" else self.sigma * c

    def sigma_from(self, sigma: np.ndarray, quantity: str) -> np.ndarray:
        """The inverse of :meth:`sigma_of`: ``sigma`` in ``quantity`` units, converted to this file's units."""
        if quantity == self.quantity:
            return sigma
        c = self.cos_theta_i
        return sigma * c if self.quantity == "intensity" else sigma / c

    def values_of(self, quantity: str) -> np.ndarray:
        if quantity not in QUANTITIES:
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        return self.brdf if quantity == "brdf" else self.intensity

    def geometry(self, dtype=None) -> Geometry:
        return Geometry.from_degrees(self.theta_i, self.phi_i, self.theta_o, self.phi_o, dtype=dtype)

    @property
    def channels(self) -> tuple[str, ...]:
        """Distinct channel labels in order of first appearance (() when there is no channel column)."""
        return self.channel_codes[0]

    @functools.cached_property
    def channel_codes(self) -> tuple[tuple[str, ...], np.ndarray]:
        """(the distinct channel labels in order of first appearance, each sample's index into them), from one
        sort of the labels (a 31-channel file's 44 609 labels: 15 ms, paid eight times a fit before it was kept;
        :meth:`replace` hands it on while the channel column stays)."""
        if self.channel is None:
            return (), np.zeros(len(self), dtype=np.int32)
        distinct, first, inverse = np.unique(self.channel, return_index=True, return_inverse=True)
        order = np.argsort(first)  # sorted label -> its rank by first appearance
        rank = np.empty(len(order), dtype=np.int32)
        rank[order] = np.arange(len(order), dtype=np.int32)
        codes = rank[inverse.reshape(-1)]
        codes.setflags(write=False)
        return tuple(distinct[order].tolist()), codes

    @property
    def signed_theta_o(self) -> np.ndarray:
        """In-plane viewing angle: > 0 on the mirror side (phi_o = phi_i + 180), < 0 towards the light."""
        return np.where(_near(np.mod(self.phi_o - self.phi_i, 360.0), 180.0), self.theta_o, -self.theta_o)

    # --- copies and selections ------------------------------------------------
    def replace(self, **changes) -> Measurements:
        if set(changes) == {"sigma"} and changes["sigma"] is not None:
            return self._with_sigma(changes["sigma"])
        out = dataclasses.replace(self, **changes)
        if "channel" not in changes and "channel_codes" in self.__dict__:  # the same labels: the same codes
            out.__dict__["channel_codes"] = self.__dict__["channel_codes"]
        if _ANGLES.isdisjoint(changes) and "_by_direction" in self.__dict__:
            out.__dict__["_by_direction"] = self.__dict__["_by_direction"]
        return out

    def _with_sigma(self, sigma) -> Measurements:
        """A copy with another sigma, only that checked (the noise model's passes make one a problem a pass; a
        whole validation of the values and angles was a tenth of the host's work in a batch). Every derived
        quantity kept (none depends on sigma)."""
        sigma = _frozen(sigma).reshape(-1)
        if sigma.size != len(self):
            raise MeasurementError(f"{self.source}: sigma has {sigma.size} entries, value has {len(self)}")
        bad = ~(sigma > 0) | ~np.isfinite(sigma)
        if np.any(bad):
            raise MeasurementError(f"{self.source}: sample {int(np.argmax(bad))}: sigma is not a positive number")
        out = copy.copy(self)
        object.__setattr__(out, "sigma", sigma)
        return out

    def by_direction(self, compute: Callable[[Measurements], T]) -> T:
        """``compute(self)``, once: for what depends on the directions alone (the clusters of the robust errors,
        the angles the verdicts bin by), which every copy that keeps the directions shares."""
        cache = self.__dict__.setdefault("_by_direction", {})
        if compute not in cache:
            cache[compute] = compute(self)
        return cache[compute]

    def select(self, mask) -> Measurements:
        mask = np.asarray(mask)
        if mask.dtype == bool and mask.shape != (len(self),):
            raise ValueError(f"mask has shape {mask.shape}, expected ({len(self)},)")
        take = lambda a: None if a is None else a[mask]  # noqa: E731
        return self.replace(
            theta_i=self.theta_i[mask], phi_i=self.phi_i[mask], theta_o=self.theta_o[mask], phi_o=self.phi_o[mask],
            value=self.value[mask], sigma=take(self.sigma), channel=take(self.channel),
        )

    def in_plane(self) -> Measurements:
        """Samples in the plane of incidence (phi_o - phi_i = 0 or 180 degrees, within ANGLE_TOLERANCE)."""
        rel = np.mod(self.phi_o - self.phi_i, 180.0)
        plane = _near(rel, 0.0) | _near(rel, 180.0)
        return self.select(plane | (self.theta_o <= ANGLE_TOLERANCE) | (self.theta_i <= ANGLE_TOLERANCE))

    def at_incidence(self, theta_i: float, tol: float = ANGLE_TOLERANCE) -> Measurements:
        return self.select(np.abs(self.theta_i - theta_i) <= tol)

    def of_channel(self, label: str) -> Measurements:
        if self.channel is None:
            raise ValueError(f"{self.source} has no channel column")
        if label not in self.channels:
            raise ValueError(f"{self.source} has no channel {label!r}; it has {', '.join(self.channels)}")
        return self.select(self.channel == label)

    def within(self, max_theta: float) -> Measurements:
        """Samples with both theta_i and theta_o <= max_theta (a scene's angular domain)."""
        return self.select((self.theta_i <= max_theta) & (self.theta_o <= max_theta))

    def scanned_incidences(self, min_samples: int = 5, min_fraction: float = 0.01) -> np.ndarray:
        """Incidence angles with an in-plane scan: at least ``min_samples`` samples in the plane, and at least
        ``min_fraction`` of that incidence's samples (the few samples of a scattered hemisphere that happen to
        fall within ANGLE_TOLERANCE of the plane are not a scan)."""
        plane = self.in_plane()
        out = []
        for g in plane.incidence_groups:
            theta = plane.theta_i[g].mean()
            if g.size >= max(min_samples, min_fraction * len(self.at_incidence(theta))):
                out.append(theta)
        return np.array(out)

    @property
    def incidence_angles(self) -> np.ndarray:
        """The distinct incidence angles, those within ANGLE_TOLERANCE of each other counted as one (their mean)."""
        return np.array([self.theta_i[g].mean() for g in self.incidence_groups])

    @functools.cached_property
    def incidence_groups(self) -> list[np.ndarray]:
        """Sample indices by incidence angle, angles within ANGLE_TOLERANCE of the previous one joined, in order."""
        if not len(self):
            return []
        order = np.argsort(self.theta_i, kind="stable")
        breaks = np.flatnonzero(np.diff(self.theta_i[order]) > ANGLE_TOLERANCE) + 1
        return np.split(order, breaks)

    def check_warnings(self) -> None:
        """Warn (MeasurementWarning) about repeated geometries. (H cannot reach the horizon: both polar angles are
        below 90 degrees, so N.L + N.E > 0.)"""
        key = np.stack([self.theta_i, np.mod(self.phi_i, 360), self.theta_o, np.mod(self.phi_o, 360)], axis=1)
        labels = self.channel_codes[1]
        full = np.concatenate([key, labels[:, None].astype(float)], axis=1)
        n_unique = len(unique_rows(full)[0]) if len(self) else 0
        if n_unique < len(self):
            warnings.warn(f"{self.source}: {len(self) - n_unique} samples repeat an earlier geometry "
                          "(kept; they count as independent measurements)", MeasurementWarning, stacklevel=3)
