"""Model comparison: every model fitted to the same data, with residuals, information criteria,
evaluation cost and identifiability in words."""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Sequence

import numpy as np

from .._data._measurements import ANGLE_TOLERANCE, Measurements
from .._data._scene import Scene
from .._fit._results import FitResult, evaluate_brdf
from .._judge._api import fit, in_scene
from .._models._energy import IMPLAUSIBLE
from .._models._family import families
from .._models._names import model as make_model
from .._programs import kept
from .._terms._geometry import Geometry

STRONG_CORRELATION = 0.95


@functools.cache
def _timing_geometry(n: int) -> Geometry:
    """n random geometries, built once for every model timed in this process."""
    rng = np.random.default_rng(0)
    ti, to = rng.uniform(0, 85, n), rng.uniform(0, 85, n)
    pi, po = rng.uniform(-180, 180, n), rng.uniform(-180, 180, n)
    return Geometry.from_degrees(ti, pi, to, po)


@functools.cache
def evaluation_cost_ns(components: str, n: int = 65536, repeats: int = 9) -> float:
    """Wall time per sample (ns) of the jitted BRDF on n random geometries, after compilation.

    The minimum over repeats, not the median: the code is deterministic, so
    the fastest run is the one least disturbed by the (shared, noisy) machine.
    (n = 65536: 1-5 ms a run, long against the timer, short enough that timing select's ~30 candidates takes
    about a second.) Kept with brdffit's programs (brdffit._programs.kept): measured once per machine and version.
    """
    return kept(f"evaluation_cost_ns({components!r}, n={n}, repeats={repeats})",
                lambda: _measure_cost_ns(components, n, repeats))


def _measure_cost_ns(components: str, n: int, repeats: int) -> float:
    m = make_model(components)
    geom = _timing_geometry(n)
    params = {k: np.asarray(v, dtype=float) for k, v in m.defaults.items()}
    evaluate_brdf(m, params, geom).block_until_ready()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluate_brdf(m, params, geom).block_until_ready()
        times.append(time.perf_counter() - t0)
    return min(times) / n * 1e9


TRANSCENDENTAL_FLOPS = 20  # an exp, log, pow or sqrt counted as this many flops (~10-40 on x86 in libm/XLA)


@functools.cache
def evaluation_cost_flops(components: str, n: int = 1024) -> float:
    """Operations per sample of the model's BRDF, from XLA's cost analysis of its compiled evaluation: flops,
    plus :data:`TRANSCENDENTAL_FLOPS` per transcendental, plus one for the store. Deterministic, unlike a timing:
    ``select`` ranks by it, so that the same file always gives the same choice. Kept with brdffit's programs."""
    return kept(f"evaluation_cost_flops({components!r}, n={n}, transcendental={TRANSCENDENTAL_FLOPS})",
                lambda: _count_flops(components, n))


def _count_flops(components: str, n: int) -> float:
    import jax

    m = make_model(components)
    params = {k: np.asarray(v, dtype=float) for k, v in m.defaults.items()}
    cost = jax.jit(m.brdf).lower(params, _timing_geometry(n)).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    ops = float(cost.get("flops", 0.0)) + TRANSCENDENTAL_FLOPS * float(cost.get("transcendentals", 0.0))
    return ops / n + 1.0  # and one for writing the value, so that a constant (lambert) costs 1


MAX_INCIDENCE_GROUPS = 12  # more distinct incidence angles than this (scattered data) are binned by 10 degrees


def incidence_groups(m: Measurements) -> list[tuple[str, np.ndarray]]:
    """(label, mask) per incidence angle, or per 10-degree range of them when the data have many (hemisphere
    samples, where every sample has its own theta_i)."""
    angles = m.incidence_angles
    if len(angles) <= MAX_INCIDENCE_GROUPS:
        return [(f"{ti:.4g}", np.abs(m.theta_i - ti) <= ANGLE_TOLERANCE) for ti in angles]
    bins = np.floor(m.theta_i / 10.0).astype(int)
    return [(f"{10 * b}-{10 * b + 10}", bins == b) for b in np.unique(bins)]


def residuals_by_incidence(m: Measurements, r: FitResult) -> dict[str, dict[str, float]]:
    """Per incidence angle (or 10-degree range): rms relative residual and, in the plane of incidence, where
    data and model peak."""
    out = {}
    y_all = m.values_of(r.quantity)
    f_all = r.predict(m)
    for label, sel in incidence_groups(m):
        y, f = y_all[sel], f_all[sel]
        entry = {"n_samples": int(sel.sum()), "rmse_rel": float(np.sqrt(np.mean(((y - f) / np.where(y > 0, y, 1)) ** 2)))}
        part = m.select(sel).in_plane()
        if len(part) >= 3 and np.ptp(part.theta_i) <= ANGLE_TOLERANCE:
            v = part.signed_theta_o
            entry["peak_data_deg"] = float(v[np.argmax(part.values_of(r.quantity))])
            entry["peak_model_deg"] = float(v[np.argmax(r.predict(part))])
        out[label] = entry
    return out


def identifiability(r: FitResult) -> list[str]:
    """What these data do not determine, in words, and what measurement would."""
    lines = [w for w in r.warnings if not w.startswith(IMPLAUSIBLE)]  # energy is not about what the data determine
    names = list(r.correlation_names)
    corr = r.correlation
    if corr is not None and len(names) > 1:
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                rho = corr[i, j]
                if np.isfinite(rho) and abs(rho) > STRONG_CORRELATION:
                    pair = {names[i], names[j]}
                    hint = ("samples far from the specular peak (and at several incidence angles) separate the diffuse "
                            "from the specular part" if pair == {"kd", "ks"} else
                            "grazing-angle samples (theta above 80 degrees) separate the Fresnel rise from the "
                            "lobe's amplitude" if "n" in pair else
                            "denser samples around the specular peak separate them")
                    lines.append(f"{names[i]} and {names[j]} trade off (correlation {rho:+.3f}): {hint}")
    sv = list(r.singular_values)
    if len(sv) > 1 and sv[-1] > 0:
        cond = sv[0] / sv[-1]
        if cond > 1e8:
            lines.append(f"the Jacobian's condition number is {cond:.2g}: some combination of parameters is not "
                         "determined; fix one (--fix) or add measurements")
    if not lines:
        lines.append("all parameters are determined by these data (no strong correlations, no flags)")
    return lines


@dataclasses.dataclass(frozen=True)
class Comparison:
    """Several models fitted to the same data: their fits, evaluation costs and residuals per incidence, with
    ``summary()`` (the table and per-incidence residuals) and ``to_json()`` (docs/conventions.md section 5)."""

    results: tuple[FitResult, ...]
    costs: dict[str, float]
    by_incidence: dict[str, dict]
    source: str

    scene: dict | None = None

    def row(self, r: FitResult) -> dict:
        return {"model": r.model, "components": (r.components or r.model), "converged": r.converged,
                "rmse": r.rmse, "rmse_rel": r.rmse_rel, "chi2_dof": r.chi2_dof, "aic": r.aic, "bic": r.bic,
                "n_params": r.n_params, "cost_ns_per_sample": self.costs[r.model],
                "cost_flops_per_sample": evaluation_cost_flops(r.components or r.model), "params": r.params,
                "adequate": r.adequate, "visual": None if r.visual is None else r.visual.to_json(),
                "residuals_by_incidence": self.by_incidence[r.model], "identifiability": identifiability(r),
                "message": r.message}

    def to_json(self) -> dict:
        best = min(self.results, key=lambda r: r.aic)
        return {"source": self.source, "models": [self.row(r) for r in self.results], "best_aic": best.model,
                "scene": self.scene}

    def table_rows(self) -> list[list[str]]:
        rows = [["model", "rmse", "rmse_rel", "chi2/dof", "AIC", "BIC", "params", "ns/sample", "statistically",
                 "p95 ΔE_ITP", "visually", "converged"]]
        for r in self.results:
            v = r.visual
            rows.append([r.model, f"{r.rmse:.4g}", f"{r.rmse_rel:.4g}", "—" if r.chi2_dof is None else f"{r.chi2_dof:.3g}",
                         f"{r.aic:.6g}", f"{r.bic:.6g}", str(r.n_params), f"{self.costs[r.model]:.3g}",
                         {True: "adequate", False: "not adequate", None: "—"}[r.adequate],
                         "—" if v is None else f"{v.delta_e['p95']:.3g}",
                         "—" if v is None else ("not visible" if v.adequate else "visible"),
                         "yes" if r.converged else "NO"])
        return rows

    def identifiability_lines(self) -> list[str]:
        return [f"{r.model}: {line}" for r in self.results for line in identifiability(r)]

    def summary(self) -> str:
        rows = self.table_rows()
        widths = [max(len(str(row[j])) for row in rows) + 2 for j in range(len(rows[0]))]  # never run together
        lines = ["".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
        for r in self.results:
            inc = self.by_incidence[r.model]
            per = ", ".join(f"{k}°: {v['rmse_rel']:.3f}" + (f" (peak {v['peak_model_deg']:+.0f}° vs data "
                                                               f"{v['peak_data_deg']:+.0f}°)" if "peak_data_deg" in v else "")
                            for k, v in inc.items())
            lines.append(f"  {r.model} relative rms by incidence: {per}")
        return "\n".join(lines)


def compare(measurements: Measurements, models: Sequence[str], *, residual: str | None = None,
            fits: dict[str, FitResult] | None = None, scene: Scene | None = None) -> Comparison:
    """Fit every model (least squares) to the same data and collect the comparison, with both verdicts of each
    (``scene``: only the directions it shows, its weights in the visual verdict). The one-lobe models share
    one compiled program (brdffit._models._family)."""
    if not models:
        raise ValueError("give at least one model to compare")
    if scene is not None:
        measurements = in_scene(measurements, scene)
    results, costs, by_inc = [], {}, {}
    mods = [make_model(spec) for spec in models]
    shared = families(mods)
    for mod in mods:
        r = (fits or {}).get(mod.components_form) or fit(measurements, mod, residual=residual, scene=scene,
                                                         family=shared.get(mod.components_form), exact_refits=False)
        results.append(r)
        costs[r.model] = evaluation_cost_ns(mod.components_form)
        by_inc[r.model] = residuals_by_incidence(measurements, r)
    return Comparison(tuple(results), costs, by_inc, measurements.source, None if scene is None else scene.to_json())
