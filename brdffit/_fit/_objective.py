"""The objective both fits share: a fit's static Spec, the variable-projection residual, the full residual.

Nonlinear parameters (roughness, n) live in an unconstrained space (brdffit._fit._transforms); kd and ks
enter linearly and are solved exactly, within their bounds, for every trial of the nonlinear ones
(variable projection, Golub & Pereyra 1973; brdffit._fit._linear). Least squares (brdffit._fit._assemble, brdffit._judge._lsq) and
MCMC (brdffit._judge._mcmc) both build on this module, neither on the other.
"""

from __future__ import annotations

import dataclasses
import functools
import types
from collections.abc import Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .._data._channels import DEFAULT_PER_CHANNEL, Channels, base_name
from .._data._measurements import Measurements, unique_rows
from .._models._model import OFFSET, Model
from .._models._parameters import lobe_base
from .._pytrees import pytree, static
from .._terms._geometry import Geometry
from ._linear import _bounded_linear_lsq, _bounded_lsq_from_gram, _per_channel_with_shared_lsq
from ._problem import Data
from ._residuals import residual
from ._transforms import Transform

N_WORKING_MAX = 1e4  # n beyond this is indistinguishable (F0 > 0.9996): the fit's upper bound for n


@pytree
class Spec:
    """Everything static about a fit: one compilation per Spec and array shape."""

    model: Model = static()
    kind: str = static()
    quantity: str = static()
    nonlinear: tuple[tuple[str, Transform], ...] = static()
    linear: tuple[tuple[str, float, float], ...] = static()
    fixed: tuple[str, ...] = static()
    max_steps: int = static()
    rtol: float = static()
    refine: int = static(default=3)
    channels: Channels = static(default=Channels())
    # the optimistix solver, by name, that takes the best start to convergence on all the data (see _finish);
    # a name, so that a warm run that loads its programs from disk never imports optimistix (0.25 s)
    continuation: str = static(default="GaussNewton")

    @property
    def all_names(self) -> tuple[str, ...]:
        """Every parameter in model order, per-channel ones once per channel ('kd[R]', ...)."""
        return self.channels.expand(self.model.param_names, self.fixed)

    @property
    def free_names(self) -> tuple[str, ...]:
        free = {n for n, _ in self.nonlinear} | {e for n, _, _ in self.linear for e in self.channels.names_of(n)}
        return tuple(n for n in self.all_names if n in free)


def _natural(spec: Spec, u, fixed):
    return {**fixed, **{n: tr.to_natural(u[i]) for i, (n, tr) in enumerate(spec.nonlinear)}}


def _projected(spec: Spec, data: Data, geom, fixed, u):
    """Nonlinear parameters -> (all parameters with kd, ks solved exactly, weighted linear residual).

    In a joint fit of several channels kd and ks are solved per channel (the
    samples of the other channels weighted out): the problem is block-diagonal.
    With kd per channel and ks shared (a white highlight) it is solved exactly
    by :func:`_per_channel_with_shared_lsq`.
    """
    if isinstance(geom, ChannelGrid):  # ``data`` laid out on it (channel_grid): the same residuals, reordered
        return project_natural(spec, data, None, fixed, _natural(spec, u, fixed), grid=geom)
    return project_natural(spec, data, geom, fixed, _natural(spec, u, fixed))


@pytree
class ChannelGrid:
    """A joint fit of several channels laid out as a (channels x directions) grid: sample c * D + d is
    channel c at direction d, absent pairs carrying weight 0 (:func:`channel_grid`).

    A spectral file repeats every direction once per channel (Cornell: 1 439 directions x 31 wavelengths).
    When no nonlinear parameter is per channel, the linear basis depends on the direction alone: it is
    evaluated once per direction, and each channel's normal equations are matrix products, not scatters
    (garnet's marginal likelihood, 16 walkers: 2.6 ms against 60 ms)."""

    geometry: Geometry  # the D distinct directions
    n_channels: int = static()


def channel_grid(spec: Spec, data: Data, max_fill: float = 2.0) -> tuple[Data, ChannelGrid] | None:
    """One problem's packed ``data`` rearranged on its :class:`ChannelGrid`, or None where that does not
    apply or pay: one channel, a nonlinear parameter or a free amplitude shared across channels, a direction
    measured twice in one channel, or a grid more than ``max_fill`` times the samples."""
    laid = grid_layout(spec, data, max_fill)
    return None if laid is None else (laid[0], grid_of(spec, laid[1]))


def grid_of(spec: Spec, angles) -> ChannelGrid:
    """The :class:`ChannelGrid` of the (4, D) directions in degrees of :func:`grid_layout` (traced or not)."""
    return ChannelGrid(Geometry.from_degrees(*(jnp.asarray(angles[j]) for j in range(4))), len(spec.channels.labels))


def sample_directions(m: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """The distinct directions (D, 4) of ``m``'s samples, in degrees, and each sample's index into them (for
    :func:`grid_layout`: a sort of every sample, kept per set of directions with ``m.by_direction``)."""
    angles = np.stack([np.asarray(a, np.float64) for a in (m.theta_i, m.phi_i, m.theta_o, m.phi_o)], axis=1)
    return unique_rows(angles)


def grid_layout(spec: Spec, data: Data, max_fill: float = 2.0, directions: Callable[[int], int] | None = None,
                measured: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Data, np.ndarray] | None:
    """:func:`channel_grid` in NumPy alone: the data on the grid and its (4, D) directions in degrees.
    ``directions``: the number of directions to pad the grid to, from the number measured (padding directions
    carry weight 0 in every channel), so that files of similar size share compiled programs. ``measured``: the
    problem's :func:`sample_directions`, when known (``data`` packs its samples first, padding after)."""
    n_ch = len(spec.channels.labels)
    if n_ch < 2 or not spec.linear or spec.model.amplitude_steps or any(  # EON's linearised kd: its basis is per channel
            spec.channels.is_per_channel(base_name(n)) for n, _ in spec.nonlinear) or not all(
            spec.channels.is_per_channel(n) for n, _, _ in spec.linear):
        return None
    real = np.asarray(data.weight) > 0
    if measured is not None and not real[len(measured[1]):].any():
        distinct, d = measured[0], measured[1][real[:len(measured[1])]]
    else:
        angles = np.stack([np.asarray(a, np.float64)[real] for a in (data.theta_i, data.phi_i, data.theta_o,
                                                                       data.phi_o)], axis=1)
        distinct, d = unique_rows(angles)
    if directions is not None and len(distinct):
        distinct = np.concatenate([distinct, np.repeat(distinct[:1], directions(len(distinct)) - len(distinct), 0)])
    c = np.asarray(data.channel)[real]
    size = n_ch * len(distinct)
    cell = c * len(distinct) + d
    if size > max_fill * len(cell) or (len(cell) and np.bincount(cell, minlength=size).max() > 1):
        return None
    fields = {}
    for f in dataclasses.fields(data):
        x = np.asarray(getattr(data, f.name))[real]
        fill = {"weight": 0.0, "y": 1.0, "divisor": 1.0, "linear_divisor": 1.0, "eps": 1.0}.get(f.name)
        if f.name == "channel":
            fields[f.name] = np.repeat(np.arange(n_ch, dtype=x.dtype), len(distinct))
        elif fill is None:  # the angles: every cell its direction's
            fields[f.name] = np.tile(distinct[:, ("theta_i", "phi_i", "theta_o", "phi_o").index(f.name)], n_ch)
        else:
            grid = np.full(size, fill, dtype=x.dtype)
            grid[cell] = x
            fields[f.name] = grid
    return Data(**fields), np.ascontiguousarray(distinct.T)


def linear_basis_at(spec: Spec, data: Data, geom, params) -> dict:
    """The model's linear basis (kd, ks per lobe) at every sample."""
    return spec.model.linear_basis(spec.channels.per_sample(params, data.channel), geom, spec.quantity)


def _grid_basis(spec: Spec, grid: ChannelGrid, params):
    """(D, k): the free linear parameters' basis once per direction, and the fixed ones' sum (D,)."""
    index = jnp.zeros(grid.geometry.n_dot_l.shape, jnp.int32)
    basis = spec.model.linear_basis(spec.channels.per_sample(params, index), grid.geometry, spec.quantity)
    dtype = next(iter(basis.values())).dtype
    offset = sum((params[n] * basis[n] for n in basis if n in spec.fixed), basis.get(OFFSET, jnp.zeros_like(index, dtype)))
    return jnp.stack([basis[n] for n, _, _ in spec.linear], axis=1), offset


def _grid_normal_equations(spec: Spec, data: Data, grid: ChannelGrid, params):
    """Each channel's normal matrix (C, k, k) and right-hand side (C, k), as matrix products over the
    directions; the weights (C, D) and the values less the fixed terms (C, D)."""
    cols, offset = _grid_basis(spec, grid, params)
    w = (data.weight / data.linear_divisor).reshape(grid.n_channels, -1)
    y = data.y.reshape(grid.n_channels, -1) - offset
    w2 = w * w
    gram = jnp.einsum("cd,dij->cij", w2, cols[:, :, None] * cols[:, None, :])
    return gram, jnp.einsum("cd,di->ci", w2 * y, cols), cols, w, y


def linear_normal_matrices(spec: Spec, data: Data, geom, params, grid: ChannelGrid | None = None):
    """(channels, k, k): each channel's weighted normal matrix of the free linear parameters (kd, ks) at
    ``params``' nonlinear values, by segment sums (or matrix products on a ``grid``)."""
    if grid is not None:
        return _grid_normal_equations(spec, data, grid, params)[0]
    basis = linear_basis_at(spec, data, geom, params)
    wc = jnp.stack([basis[n] for n, _, _ in spec.linear], axis=1) * (data.weight / data.linear_divisor)[:, None]
    n_ch = max(len(spec.channels.labels), 1)
    return jax.ops.segment_sum(wc[:, :, None] * wc[:, None, :], data.channel, num_segments=n_ch)


def linear_gram_logdet(spec: Spec, data: Data, geom, params, grid: ChannelGrid | None = None):
    """sum over channels of log det of the weighted normal matrix of the linear parameters (kd, ks) at
    ``params``' nonlinear values: the Laplace (here exact, Gaussian) volume factor of integrating them out."""
    if not spec.linear:
        return jnp.zeros((), data.y.dtype)
    gram = linear_normal_matrices(spec, data, geom, params, grid)
    ridge = 1e-13 * jnp.trace(gram, axis1=1, axis2=2)[:, None, None] * jnp.eye(len(spec.linear), dtype=gram.dtype)
    return jnp.sum(jnp.linalg.slogdet(gram + ridge)[1])


def _project_on_grid(spec: Spec, data: Data, grid: ChannelGrid, params):
    """:func:`project_natural` on a :class:`ChannelGrid`, every amplitude per channel: the residual (C * D,)."""
    gram, h, cols, w, y = _grid_normal_equations(spec, data, grid, params)
    lower, upper = [lo for _, lo, _ in spec.linear], [hi for _, _, hi in spec.linear]
    betas = jax.vmap(lambda g, hh: _bounded_lsq_from_gram(g, hh, lower, upper))(gram, h)
    params.update({f"{n}[{c}]": betas[j, i] for i, (n, _, _) in enumerate(spec.linear)
                   for j, c in enumerate(spec.channels.labels)})
    return params, (w * (y - betas @ cols.T)).reshape(-1)


def project_natural(spec: Spec, data: Data, geom, fixed, params, grid: ChannelGrid | None = None):
    """:func:`_projected` from the nonlinear parameters in natural units (``params`` includes ``fixed``, and is
    updated with the amplitudes); on the ``grid`` that :func:`channel_grid` laid ``data`` out on, if given.

    A model not linear in kd (EON) gives its basis linearised about the kd in ``params``: the first solve is
    about kd = 0, and each of the model's ``amplitude_steps`` solves again about the last solution (Gauss-Newton
    on the amplitudes, each step exact for the linearised model and about 1000x closer: tests/test_eon.py)."""
    params, r = _project_linear(spec, data, geom, fixed, params, grid)
    for _ in range(spec.model.amplitude_steps):
        params, r = _project_linear(spec, data, geom, fixed, params, grid)
    return params, r


def _project_linear(spec: Spec, data: Data, geom, fixed, params, grid: ChannelGrid | None = None):
    if grid is not None:
        return _project_on_grid(spec, data, grid, params)
    basis = linear_basis_at(spec, data, geom, params)
    offset = sum((fixed[n] * basis[n] for n in basis if n in fixed), basis.get(OFFSET, jnp.zeros_like(data.y)))
    w = data.weight / data.linear_divisor
    names = [n for n, _, _ in spec.linear]
    if not names:
        return params, w * (data.y - offset)
    cols = jnp.stack([basis[n] for n in names], axis=1)
    lower, upper = [lo for _, lo, _ in spec.linear], [hi for _, _, hi in spec.linear]
    split = [spec.channels.is_per_channel(n) for n in names]
    if any(split) and not all(split):  # one per-channel, one shared (kd per channel, a white ks)
        if len(names) != 2:
            raise ValueError("a joint fit with several lobes needs every amplitude per channel or every one shared "
                             f"(here {', '.join(n for n, sp in zip(names, split) if sp)} per channel, the rest shared)")
        labels = spec.channels.labels
        i, j = split.index(True), split.index(False)
        sums = [jax.ops.segment_sum(u * v * w * w, data.channel, num_segments=len(labels)) for u, v in
                ((cols[:, i], cols[:, i]), (cols[:, i], cols[:, j]), (cols[:, j], cols[:, j]),
                 (cols[:, i], data.y - offset), (cols[:, j], data.y - offset))]
        per, shared = _per_channel_with_shared_lsq(*sums, (lower[i], upper[i]), (lower[j], upper[j]))
        params.update({f"{names[i]}[{c}]": per[k] for k, c in enumerate(labels)})
        params[names[j]] = shared
        fit = offset + cols[:, i] * per[data.channel] + cols[:, j] * shared
    elif all(split):
        labels = spec.channels.labels
        # each channel's normal equations by segment sums: O(N k^2), not O(channels N k) as with masks
        wc = cols * w[:, None]
        wy = (data.y - offset) * w
        n_ch = len(labels)
        gram = jax.ops.segment_sum(wc[:, :, None] * wc[:, None, :], data.channel, num_segments=n_ch)
        h = jax.ops.segment_sum(wc * wy[:, None], data.channel, num_segments=n_ch)
        betas = jax.vmap(lambda g, hh: _bounded_lsq_from_gram(g, hh, lower, upper))(gram, h)
        params.update({f"{n}[{c}]": betas[j, i] for i, n in enumerate(names) for j, c in enumerate(labels)})
        fit = offset + jnp.sum(cols * betas[data.channel], axis=1)
    else:
        beta = _bounded_linear_lsq(cols * w[:, None], (data.y - offset) * w, lower, upper)
        params.update({n: beta[i] for i, n in enumerate(names)})
        fit = offset + cols @ beta
    return params, w * (data.y - fit)


def _evaluate(spec: Spec, data: Data, geom, params):
    """The model at every sample; ``params`` may hold per-channel names."""
    return spec.model.evaluate(spec.channels.per_sample(params, data.channel), geom, spec.quantity)


def _residual_and_fit(spec: Spec, data: Data, geom, params):
    """The weighted residual of ``spec.kind`` at every sample, and the model there."""
    f = _evaluate(spec, data, geom, params)
    return data.weight * residual(spec.kind, f, data.y, data.divisor, data.eps), f


def _full_residual(spec: Spec, data: Data, geom, params):
    return _residual_and_fit(spec, data, geom, params)[0]


def held_residual(spec: Spec, fixed, u, u_start):
    """Rows that hold the parameters a family's switches turn off at their start (brdffit._models._family), or
    None for a plain model. Without them those parameters' Jacobian columns are zero, and Gauss-Newton's
    least-squares step is singular; with them the step leaves them where they are."""
    held = spec.model.held(fixed)
    rows = [held[base_name(n)] * (u[i] - u_start[i]) for i, (n, _) in enumerate(spec.nonlinear) if base_name(n) in held]
    return jnp.stack(rows) if rows else None


def _cost(spec: Spec, data: Data, geom, fixed, u):
    r = _projected(spec, data, geom, fixed, u)[1]
    return jnp.sum(r * r)


@functools.lru_cache(maxsize=64)
def _transforms(spec: Spec) -> Mapping[str, Transform]:
    out = {n: tr for n, tr in spec.nonlinear}
    out.update({e: Transform(lo, hi) for n, lo, hi in spec.linear for e in spec.channels.names_of(n)})
    return types.MappingProxyType(out)  # cached and shared: read-only


def _channels_for(m: Model, channels: Channels) -> Channels:
    """The per-channel parameters that ``m`` has: the default amplitudes (kd, ks) apply where the model has
    them (a candidate without a lobe has no ks to split); any other name must be a parameter of ``m``."""
    if not channels.joint:
        return channels
    unknown = set(channels.per_channel) - set(m.param_names) - set(DEFAULT_PER_CHANNEL)
    if unknown:
        raise ValueError(f"per-channel parameter(s) {', '.join(sorted(unknown))} are not parameters of {m.name} "
                         f"({', '.join(m.param_names)})")
    # 'ks' per channel means every lobe's ks (ks_2 too), unless the later lobe's name is given on its own
    wanted = set(channels.per_channel)
    return dataclasses.replace(channels, per_channel=tuple(
        p for p in m.param_names if p in wanted or lobe_base(p) in wanted))


def _make_spec(m: Model, kind: str, quantity: str, fixed: Mapping[str, float], bounds: Mapping[str, tuple],
               max_steps: int, rtol: float, refine: int = 3, channels: Channels = Channels()) -> Spec:
    return _cached_spec(m, kind, quantity, tuple(sorted((k, float(v)) for k, v in fixed.items())),
                        tuple(sorted((k, tuple(map(float, v))) for k, v in bounds.items())), max_steps, rtol,
                        refine, channels)


@functools.lru_cache(maxsize=64)  # a Spec is immutable; building one costs as much as a fifth of a small fit
def _cached_spec(m: Model, kind: str, quantity: str, fixed_items: tuple, bounds_items: tuple,
                 max_steps: int, rtol: float, refine: int, channels: Channels) -> Spec:
    fixed, bounds = dict(fixed_items), dict(bounds_items)
    unknown = set(fixed) | set(bounds)
    unknown -= set(m.param_names) | set(m.switch_names)
    if unknown:
        raise ValueError(f"model {m.name} has no parameter(s) {', '.join(sorted(unknown))}; "
                         f"its parameters are {', '.join(m.param_names)}")
    channels = _channels_for(m, channels)
    nonlinear, linear = [], []
    for p in m.parameters:
        if p.name in fixed:
            if not p.contains(float(fixed[p.name])):
                raise ValueError(f"fixed {p.name} = {fixed[p.name]} is outside its domain "
                                 f"[{p.lower}, {p.upper}]")
            continue
        lo, hi = bounds.get(p.name, (p.lower, p.upper))
        lo, hi = max(float(lo), p.lower), min(float(hi), p.upper)
        if not lo < hi:
            raise ValueError(f"bounds for {p.name} ({lo}, {hi}) are empty within its domain [{p.lower}, {p.upper}]")
        if p.linear:
            linear.append((p.name, lo, hi))
        elif p.transform == "reflectance":
            tr = Transform(lo, min(hi, N_WORKING_MAX), kind="reflectance")
            nonlinear += [(e, tr) for e in channels.names_of(p.name)]
        else:
            nonlinear += [(e, Transform(lo, hi, kind="sine" if p.transform == "sine" else "auto"))
                          for e in channels.names_of(p.name)]
    if refine < 1:
        raise ValueError(f"refine must be >= 1, not {refine}")
    return Spec(m, kind, quantity, tuple(nonlinear), tuple(linear), tuple(sorted(fixed)), max_steps, rtol, refine,
                channels)


def channels_of(ms: Sequence[Measurements], per_channel: Sequence[str] = DEFAULT_PER_CHANNEL) -> Channels:
    """The channels of a joint fit: every problem must have the same channel labels."""
    labels = {x.channels for x in ms}
    if len(labels) > 1:
        raise ValueError("the problems in one batch have different channels (" +
                         "; ".join(f"{x.source}: {', '.join(x.channels) or 'none'}" for x in ms[:3]) +
                         "): fit them in separate batches, or one channel at a time")
    return Channels(labels.pop(), tuple(per_channel))
