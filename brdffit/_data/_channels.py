"""Joint fits of several channels (R, G, B, or wavelengths in nm) with shared and per-channel parameters.

A measurement file with a ``channel`` column holds one data set per channel
of the same surface. Roughness is a property of the surface's geometry and is
shared; the amplitudes kd and ks carry the colour and get one value per
channel; n is shared by default and may be made per-channel (spectral data,
where n(lambda) is dispersion). A per-channel parameter is named with its
channel, ``kd[R]``, ``n[550]``; a shared one keeps its plain name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import jax.numpy as jnp
import numpy as np

DEFAULT_PER_CHANNEL = ("kd", "ks", "ks_s", "base_color", "specular_color")  # the amplitudes and the renderers' colours


def base_name(name: str) -> str:
    """'kd[R]' -> 'kd'; a shared name is its own base."""
    return name.split("[", 1)[0]


def channel_of(name: str) -> str | None:
    """'kd[R]' -> 'R'; None for a shared name."""
    return name[name.index("[") + 1:-1] if "[" in name else None


@dataclasses.dataclass(frozen=True)
class Channels:
    """Which channels a fit has and which parameters vary per channel. Hashable: part of a fit's static spec.

    With fewer than two labels nothing is expanded (a plain fit).
    """

    labels: tuple[str, ...] = ()
    per_channel: tuple[str, ...] = DEFAULT_PER_CHANNEL

    @property
    def joint(self) -> bool:
        return len(self.labels) > 1

    def is_per_channel(self, base: str) -> bool:
        return self.joint and base in self.per_channel

    def names_of(self, base: str) -> tuple[str, ...]:
        return tuple(f"{base}[{c}]" for c in self.labels) if self.is_per_channel(base) else (base,)

    def expand(self, bases: Iterable[str], fixed: Iterable[str] = ()) -> tuple[str, ...]:
        """Parameter names in order, per-channel ones once per channel; fixed ones stay shared."""
        fixed = set(fixed)
        return tuple(n for b in bases for n in ((b,) if b in fixed else self.names_of(b)))

    def per_sample(self, params: Mapping, index) -> dict:
        """Expanded names -> base names, a per-channel value becoming an array over samples (by channel index)."""
        out = {}
        for name, value in params.items():
            base = base_name(name)
            if base in out or name == base:
                out.setdefault(base, value)
                continue
            out[base] = jnp.stack([params[f"{base}[{c}]"] for c in self.labels])[index]
        return out

    def of(self, params: Mapping[str, float], label: str) -> dict[str, float]:
        """One channel's parameters under their base names."""
        out = {}
        for name, value in params.items():
            c = channel_of(name)
            if c is None:
                out.setdefault(name, value)
            elif c == label:
                out[base_name(name)] = value
        return out

    def index_of(self, m) -> np.ndarray:
        """Channel index for each sample of the Measurements ``m`` (0 everywhere for a plain fit)."""
        if not self.joint or m.channel is None:
            return np.zeros(len(m), dtype=np.int32)
        distinct, codes = m.channel_codes  # kept on m: one sort of its labels, not one per call
        unknown = sorted(set(distinct) - set(self.labels))
        if unknown:
            raise ValueError(f"channel(s) {', '.join(unknown)} are not among this fit's channels {', '.join(self.labels)}")
        return np.array([self.labels.index(c) for c in distinct], dtype=np.int32)[codes]
