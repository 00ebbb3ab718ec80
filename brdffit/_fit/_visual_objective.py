"""Fitting for what shows: the visual objective (docs/conventions.md section 5e), its solve and its error bars.

The parameters minimise the scene-weighted squared ΔE_ITP components between the measured and the fitted
radiance,

    sum over directions d of w_d (720 dI_d)^2 + (360 dCt_d)^2 + (720 dCp_d)^2

(all channels of a direction together; ΔE_ITP^2 = 720^2 (dI^2 + dCt^2 / 4 + dCp^2), ITU-R BT.2124), the radiance
and ICtCp as the visual verdict makes them, in JAX (brdffit._data._colour_tables with ``xp=jnp``), solved by
optimistix's Levenberg-Marquardt in the same unconstrained coordinates as the likelihood fit
(brdffit._fit._transforms). Every parameter is solved together: under the PQ curve the amplitudes are no longer
linear. Error bars: the cluster-robust sandwich (CR3, the clusters of section 5b) of this M-estimator, whose
residuals are the weighted ΔE components.

Reference:
    Bieron & Peers (2020), "An adaptive BRDF fitting metric", Computer Graphics Forum 39(4): choosing the loss per
    material by image error.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._data._colour_tables import pq_encode, xyz_ictcp
from .._programs import program
from .._pytrees import pytree
from .._terms._geometry import Geometry
from ._sandwich import Clusters, cr3_covariance
from ._transforms import Transform

MAX_STEPS = 256


@dataclasses.dataclass(frozen=True, eq=False)
class VisualProblem:
    """One file's directions for the visual objective: ``geometry`` (D, 4) degrees; ``measured`` ICtCp (D, K, 3)
    (K = 1 for colour channels, one grey per channel otherwise); ``sqrt_weight`` (D,); ``radiance`` (D,), what
    turns BRDF into cd/m² there (203 pi cos(theta_i) times the file's scale); ``to_xyz`` (C, 3), None for greys;
    ``cluster`` (D,) each direction's cluster of the robust errors."""

    geometry: np.ndarray
    measured: np.ndarray
    sqrt_weight: np.ndarray
    radiance: np.ndarray
    to_xyz: np.ndarray | None
    cluster: np.ndarray


@dataclasses.dataclass(frozen=True)
class VisualSolution:
    values: dict[str, float]
    covariance: np.ndarray  # (P, P) over ``names``, the CR3 sandwich; inf where a parameter is not determined
    names: tuple[str, ...]
    converged: bool
    message: str
    steps: int
    cost: float  # the weighted sum of squared ΔE components at the optimum
    clusters: int


def _per_channel(values: Mapping[str, jax.Array], plain: Sequence[str], labels: Sequence[str]) -> dict[str, jax.Array]:
    """{plain name: (C,)} from the flat names ('kd[R]' per channel, 'c3' shared)."""
    out = {}
    for p in plain:
        if labels and f"{p}[{labels[0]}]" in values:
            out[p] = jnp.stack([values[f"{p}[{c}]"] for c in labels])
        else:
            out[p] = jnp.broadcast_to(values[p], (max(len(labels), 1),))
    return out


def _colour_residuals(brdf, problem: VisualProblem) -> jax.Array:
    """sqrt(w_d) (720 dI, 360 dCt, 720 dCp) of the fitted BRDF (D, C) against the measured ICtCp, flattened: each
    direction's from its own row."""
    radiance = jnp.asarray(problem.radiance)[:, None]
    if problem.to_xyz is None:
        intensity = pq_encode(jnp.maximum(radiance * brdf, 0.0), xp=jnp)
        fitted = jnp.stack([intensity, jnp.zeros_like(intensity), jnp.zeros_like(intensity)], axis=-1)
    else:
        fitted = xyz_ictcp((radiance * (brdf @ jnp.asarray(problem.to_xyz)))[:, None, :], xp=jnp)
    scaled = (fitted - jnp.asarray(problem.measured)) * jnp.asarray([720.0, 360.0, 720.0])
    return (scaled * jnp.asarray(problem.sqrt_weight)[:, None, None]).reshape(-1)


def _geometry(problem: VisualProblem) -> Geometry:
    g = problem.geometry
    return Geometry.from_degrees(g[:, 0], g[:, 1], g[:, 2], g[:, 3])


def visual_residuals(model, values, plain, labels, problem: VisualProblem) -> jax.Array:
    """sqrt(w_d) (720 dI, 360 dCt, 720 dCp) for every direction (and grey), flattened."""
    geom = _geometry(problem)
    brdf = jax.vmap(lambda p: model.brdf(p, geom))(_per_channel(values, plain, labels)).T  # (D, C)
    return _colour_residuals(brdf, problem)


def structured_residuals(model, held: Mapping[str, jax.Array], free: Sequence[str], plain: Sequence[str],
                         labels: Sequence[str], problem: VisualProblem):
    """:func:`visual_residuals` as a function of the ``free`` parameters' values (natural units; ``held`` the
    others), whose forward derivative uses the residual's structure.

    A channel's BRDF depends on its own amplitudes and the shared parameters alone, and a direction's ΔE components
    on its own BRDF row alone. So the Jacobian is each channel's derivative by its model's few parameters (one
    tangent each: 4 for blinn), carried through each direction's colour map, not a tangent per flat parameter
    through every channel (64 for blinn on a 31-channel file: garnet's visual solve 10.6 s). The same chain rule,
    so the same derivative to rounding (tests/test_visual_objective.py)."""
    geom = _geometry(problem)

    def rows(x):  # (C, Q): each channel's value of every model parameter
        per = _per_channel({**held, **dict(zip(free, x))}, plain, labels)
        return jnp.stack([per[p] for p in plain], axis=1)

    def brdf_of(row):  # (D,): one channel's BRDF at every direction
        return model.brdf(dict(zip(plain, row)), geom)

    @jax.custom_jvp
    def residuals(x):
        return _colour_residuals(jax.vmap(brdf_of)(rows(x)).T, problem)

    @residuals.defjvp
    def residuals_jvp(primals, tangents):
        (x,), (t,) = primals, tangents
        r, dr = jax.jvp(rows, (x,), (t,))
        # (C, D, Q) and the BRDF with it: of the primal alone, once a linearisation
        by_parameter, brdf = jax.vmap(jax.jacfwd(lambda row: (brdf_of(row),) * 2, has_aux=True))(r)
        d_brdf = jnp.einsum("cdq,cq->dc", by_parameter, dr)
        return jax.jvp(lambda b: _colour_residuals(b, problem), (brdf.T,), (d_brdf,))

    return residuals


def _row_clusters(problem: VisualProblem, per_direction: int) -> Clusters:
    labels = np.repeat(problem.cluster, per_direction)
    order = np.argsort(labels, kind="stable")
    ordered = labels[order]
    starts = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
    return Clusters(order, starts, "the clusters of the likelihood fit (each direction's, all its ΔE components)")


@dataclasses.dataclass(frozen=True)
class _Setup:
    """What the visual solve's program is compiled for (its static configuration)."""

    model: Any
    free: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]  # each free parameter's
    plain: tuple[str, ...]
    labels: tuple[str, ...]
    max_steps: int


@pytree
class _Arrays:
    """The visual solve's arrays: the problem's (as :class:`VisualProblem`), the held parameters' values and the
    start (unconstrained)."""

    geometry: jax.Array
    measured: jax.Array
    sqrt_weight: jax.Array
    radiance: jax.Array
    to_xyz: jax.Array | None
    held: dict[str, jax.Array]
    z0: jax.Array


def _solved_structure(setup: _Setup, arrays: _Arrays) -> tuple:
    return (0,) * 5


@program(_solved_structure)
def _solve_visual_program(setup: _Setup, arrays: _Arrays):
    """Levenberg-Marquardt on the visual objective from ``arrays.z0``, then the residuals and their Jacobian (by
    the natural parameters) at its optimum: (natural values, result code, steps, residuals, Jacobian). A Program,
    kept between processes: tracing optimistix's solver took ~2.5 s of each refit (garnet, warm)."""
    import optimistix as optx

    from ._solve import result_code

    transforms = [Transform(*b) for b in setup.bounds]
    by_natural = structured_residuals(setup.model, arrays.held, setup.free, setup.plain, setup.labels, arrays)

    def natural(z):
        return jnp.stack([tr.to_natural(z[i]) for i, tr in enumerate(transforms)])

    solver = optx.LevenbergMarquardt(rtol=1e-10, atol=1e-10)
    sol = optx.least_squares(lambda z, _: by_natural(natural(z)), solver, arrays.z0, max_steps=setup.max_steps,
                             throw=False)
    x = natural(sol.value)
    jacobian, residuals = jax.jacfwd(lambda x: (by_natural(x),) * 2, has_aux=True)(x)  # one forward pass for both
    return x, result_code(sol.result), sol.stats["num_steps"], residuals, jacobian


def solve_visual(model, problem: VisualProblem, start: Mapping[str, float], free: Sequence[str],
                 bounds: Mapping[str, tuple[float, float]], plain: Sequence[str], labels: Sequence[str],
                 max_steps: int = MAX_STEPS) -> VisualSolution:
    """Minimise the visual objective over ``free`` (flat names) from ``start`` (every name's value; the others
    held), each within its ``bounds``."""
    transforms = [Transform(*bounds[name]) for name in free]
    setup = _Setup(model, tuple(free), tuple((float(tr.lower), float(tr.upper)) for tr in transforms), tuple(plain),
                   tuple(labels), int(max_steps))
    held = {k: np.asarray(v, dtype=np.float64) for k, v in start.items() if k not in free}
    z0 = np.asarray([float(tr.to_unconstrained(np.asarray(start[name]))) for name, tr in zip(free, transforms)])
    arrays = _Arrays(*(np.asarray(a, dtype=np.float64) for a in (problem.geometry, problem.measured,
                                                                  problem.sqrt_weight, problem.radiance)),
                     None if problem.to_xyz is None else np.asarray(problem.to_xyz, dtype=np.float64), held, z0)
    x, code, steps, r, jac = (np.asarray(a) for a in _solve_visual_program(setup, arrays))
    converged, steps = int(code) == 0, int(steps)
    message = (f"converged in {steps} steps" if converged else f"did not converge: the step limit ({max_steps}) was "
               "reached" if steps >= max_steps else "did not converge: the solver failed (start from another fit)")
    values = {**{k: float(v) for k, v in held.items()}, **{name: float(v) for name, v in zip(free, x)}}
    per_direction = r.size // len(problem.cluster)
    textbook = np.linalg.pinv(jac.T @ jac)
    determined = np.isfinite(np.diag(textbook)) & (np.diag(textbook) > 0) & (np.abs(jac).sum(axis=0) > 0)
    at_bound = [tr.at_bound(values[name]) is not None for name, tr in zip(free, transforms)]
    determined &= ~np.asarray(at_bound, dtype=bool)
    clusters = _row_clusters(problem, per_direction)
    covariance = cr3_covariance(jac, r, clusters, determined)
    return VisualSolution(values, covariance, tuple(free), converged, message, steps, float(r @ r), clusters.count)


def stderr_of(solution: VisualSolution) -> dict[str, float | None]:
    out = {}
    for i, name in enumerate(solution.names):
        v = solution.covariance[i, i]
        out[name] = float(math.sqrt(v)) if math.isfinite(v) and v >= 0 else None
    return out
