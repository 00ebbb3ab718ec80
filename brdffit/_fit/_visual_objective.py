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

import jax
import jax.numpy as jnp
import numpy as np

from .._data._colour_tables import pq_encode, xyz_ictcp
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


def _fitted_ictcp(model, values, plain, labels, geom, problem: VisualProblem):
    per = _per_channel(values, plain, labels)
    brdf = jax.vmap(lambda p: model.brdf(p, geom))(per).T  # (D, C)
    radiance = jnp.asarray(problem.radiance)[:, None]
    if problem.to_xyz is None:
        intensity = pq_encode(jnp.maximum(radiance * brdf, 0.0), xp=jnp)
        return jnp.stack([intensity, jnp.zeros_like(intensity), jnp.zeros_like(intensity)], axis=-1)
    xyz = radiance * (brdf @ jnp.asarray(problem.to_xyz))
    return xyz_ictcp(xyz[:, None, :], xp=jnp)


def visual_residuals(model, values, plain, labels, problem: VisualProblem) -> jax.Array:
    """sqrt(w_d) (720 dI, 360 dCt, 720 dCp) for every direction (and grey), flattened."""
    g = problem.geometry
    geom = Geometry.from_degrees(g[:, 0], g[:, 1], g[:, 2], g[:, 3])
    d = _fitted_ictcp(model, values, plain, labels, geom, problem) - jnp.asarray(problem.measured)
    scaled = d * jnp.asarray([720.0, 360.0, 720.0])
    return (scaled * jnp.asarray(problem.sqrt_weight)[:, None, None]).reshape(-1)


def _row_clusters(problem: VisualProblem, per_direction: int) -> Clusters:
    labels = np.repeat(problem.cluster, per_direction)
    order = np.argsort(labels, kind="stable")
    ordered = labels[order]
    starts = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
    return Clusters(order, starts, "the clusters of the likelihood fit (each direction's, all its ΔE components)")


def solve_visual(model, problem: VisualProblem, start: Mapping[str, float], free: Sequence[str],
                 bounds: Mapping[str, tuple[float, float]], plain: Sequence[str], labels: Sequence[str],
                 max_steps: int = MAX_STEPS) -> VisualSolution:
    """Minimise the visual objective over ``free`` (flat names) from ``start`` (every name's value; the others
    held), each within its ``bounds``."""
    import optimistix as optx  # here: a warm process that never fits this way does not import it (0.25 s)

    transforms = [Transform(*bounds[name]) for name in free]
    held = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in start.items() if k not in free}

    def natural(z):
        return {**held, **{name: tr.to_natural(z[i]) for i, (name, tr) in enumerate(zip(free, transforms))}}

    def residual(z, _):
        return visual_residuals(model, natural(z), plain, labels, problem)

    z0 = jnp.asarray([float(tr.to_unconstrained(np.asarray(start[name]))) for name, tr in zip(free, transforms)])
    solver = optx.LevenbergMarquardt(rtol=1e-10, atol=1e-10)
    sol = optx.least_squares(residual, solver, z0, max_steps=max_steps, throw=False)
    converged = bool(sol.result == optx.RESULTS.successful)
    steps = int(sol.stats.get("num_steps", 0))
    message = (f"converged in {steps} steps" if converged else f"did not converge: the step limit ({max_steps}) was "
               "reached" if steps >= max_steps else "did not converge: the solver failed (start from another fit)")
    values = {k: float(v) for k, v in natural(sol.value).items()}
    x = jnp.asarray([values[name] for name in free])

    def by_natural(x):
        return visual_residuals(model, {**held, **dict(zip(free, x))}, plain, labels, problem)

    # one program: run eagerly, the forward Jacobian compiles each of its hundreds of operations in every process
    r, jac = (np.asarray(a) for a in jax.jit(lambda x: (by_natural(x), jax.jacfwd(by_natural)(x)))(x))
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
