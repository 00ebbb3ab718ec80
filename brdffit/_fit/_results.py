"""Fit results: immutable, with the JSON form of docs/conventions.md section 5."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._data._channels import Channels, base_name
from .._models._parameters import lobe_base
from .._programs import program
from .._terms._geometry import Geometry

BASINS_NEAR = 0.05  # a thorough search lists the basins within 5 % of the best cost (brdffit._judge._basins)


@program(lambda mod, params, geom: 0)
def evaluate_brdf(mod, params, geom):
    """A model's BRDF, compiled once per model and shapes (and kept between processes: brdffit._programs)."""
    return mod.brdf(params, geom)


@program(lambda mod, params, *angles: 0)
def evaluate_at_degrees(mod, params, theta_i, phi_i, theta_o, phi_o):
    """:func:`evaluate_brdf` at directions in degrees, the geometry computed inside the program (built eagerly, its
    two dozen small operations took 8 of a 2000-sample prediction's 9 ms)."""
    return mod.brdf(params, Geometry.from_degrees(theta_i, phi_i, theta_o, phi_o))


class FitError(RuntimeError):
    """Raised by ``fit(..., throw=True)`` when a fit did not converge; the message says why and what to try."""


@dataclasses.dataclass(frozen=True)
class ParameterEstimate:
    """One parameter's value with its stated standard error and 95 % interval (None where undefined), whether it
    was held fixed, and a note (e.g. a one-sided interval at a bound)."""

    value: float
    stderr: float | None = None
    ci95: tuple[float, float] | None = None
    fixed: bool = False
    note: str | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"value": _num(self.value), "stderr": _num(self.stderr),
                               "ci95": None if self.ci95 is None else [_num(self.ci95[0]), _num(self.ci95[1])]}
        if self.fixed:
            out["fixed"] = True
        if self.note:
            out["note"] = self.note
        return out


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


@dataclasses.dataclass(frozen=True)
class Diagnostics:
    """How an MCMC run went: its length against the autocorrelation time, acceptance, effective samples."""

    n_steps: int
    n_walkers: int
    burn: int
    thin: int
    tau_max: float
    tau_factor: float  # the run stops once it is longer than this many autocorrelation times
    acceptance: float
    converged: bool
    ess_min: float
    seed: int
    noise_inferred: bool
    n_sampled: int  # parameters the walkers move (kd, ks of several channels are integrated out)
    linear_integrated: bool
    moves: str

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, eq=False)
class Posterior:
    """What an MCMC fit adds: the per-parameter summary (median, quantiles, ESS, tau, one-sided bounds), the
    chain's diagnostics, the priors in words, the thinned samples and chain, and the least-squares start."""

    summary: Mapping[str, Mapping[str, Any]]
    diagnostics: Diagnostics
    priors: Mapping[str, str]
    samples: np.ndarray  # (draws, parameters) in natural units, thinned after burn-in
    sample_names: tuple[str, ...]
    chain: np.ndarray  # (draws, walkers, sampled parameters) in sampling space
    start: FitResult
    adjustment: Mapping[str, Any] = dataclasses.field(default_factory=dict)  # the likelihood's, under misfit

    def to_json(self) -> dict[str, Any]:
        return {"posterior": dict(self.summary), "diagnostics": self.diagnostics.to_json(), "lsq": self.start.to_json(),
                "priors": dict(self.priors), "likelihood_adjustment": dict(self.adjustment)}


class Deferred:
    """A judgment made when it is first read, once (``fit`` defers the visual verdict and the energy to it): its
    value is kept, and a result copied before it was read shares it."""

    __slots__ = ("_compute", "_value", "_done")

    def __init__(self, compute: Callable[[], Any]):
        self._compute, self._value, self._done = compute, None, False

    def value(self) -> Any:
        if not self._done:
            self._value, self._done, self._compute = self._compute(), True, None
        return self._value


@dataclasses.dataclass(frozen=True, eq=False, init=False)
class FitResult:
    """One fitted model. ``params`` is name -> value; ``estimates`` carries stderr and intervals.

    ``converged`` is False whenever the optimum cannot be trusted; ``message``
    says why in words. Parameter values are never NaN: a failed fit reports the
    best point it reached and says it failed.
    """

    model: str
    method: str
    converged: bool
    message: str
    estimates: Mapping[str, ParameterEstimate]
    n_samples: int
    residual: str
    rmse: float
    rmse_rel: float
    cost: float
    aic: float
    bic: float
    chi2_dof: float | None = None
    correlation: np.ndarray | None = None
    correlation_names: tuple[str, ...] = ()
    _warnings: tuple[str, ...] = ()  # read as ``warnings``, with the energy's when that is implausible
    quantity: str = "brdf"
    source: str = ""
    channels: tuple[str, ...] = ()
    unexplained: float = math.nan  # rms(y - f) / rms(y): the fraction of the signal the fit leaves (predicting 0: 1)
    noise: Any = None  # brdffit._noise.NoiseModel when the noise model was estimated
    adequate: bool | None = None  # whether the model describes the data (brdffit._adequacy); None: not judged
    components: str = ""  # the model in component form ('lambert+trowbridge-reitz+v-groove+fresnel')
    fixed: Mapping[str, float] = dataclasses.field(default_factory=dict)
    metadata: Mapping[str, str] = dataclasses.field(default_factory=dict)  # the measurement file's
    singular_values: tuple[float, ...] = ()  # of the Jacobian at the optimum (identifiability)
    n_starts: int = 0
    steps: int = 0
    continuation: str = ""  # the solver that finished the fit ('GaussNewton', or LM after a GN failure)
    posterior: Posterior | None = None  # MCMC only
    _energy: Any = dataclasses.field(default=None, repr=False)  # read as ``energy`` (a Deferred until then)
    uncertainty: Any = None  # brdffit._fit._sandwich.Uncertainty: how the stated errors were made
    relative_meaningful: bool = True  # positive data within four decades: the relative RMSE is worth stating
    search: str = "grid"  # how the starts were searched (brdffit.fit_many's ``search``)
    basins: tuple = ()  # search="thorough": the basins within 5 % of the best cost (brdffit._judge._basins)
    _visual: Any = dataclasses.field(default=None, repr=False)  # read as ``visual`` (a Deferred until then)
    # the solver's model values at the fitted samples: (the measurements, the params they are at, the values), which
    # predict() returns for those measurements at those params instead of evaluating the model again
    _fitted: Any = dataclasses.field(default=None, repr=False)

    def __init__(self, **values):
        given = {_ALIASES.get(k, k): v for k, v in values.items()}
        for name, default, factory in _fields_of(FitResult):
            if name in given:
                value = given.pop(name)
            elif factory is not None:
                value = factory()
            elif default is not dataclasses.MISSING:
                value = default
            else:
                raise TypeError(f"FitResult needs {name}")
            object.__setattr__(self, name, value)
        if given:
            raise TypeError(f"FitResult has no field {', '.join(sorted(given))}")

    @property
    def energy(self):
        """brdffit._models._energy.Energy: the albedo over theta_i, made when first read (``fit`` asks for it)."""
        return _resolved(self._energy)

    @property
    def visual(self):
        """brdffit._judge._visual.Visual: whether the misfit is visible, judged when first read (``fit`` asks for
        it; the command line, the JSON and the reports read it)."""
        return _resolved(self._visual)

    @property
    def warnings(self) -> tuple[str, ...]:
        """The notes of the solve and of its judges; the energy's verdict among them when the albedo exceeds 1."""
        e = self.energy
        extra = () if e is None or e.plausible or e.verdict() in self._warnings else (e.verdict(),)
        return self._warnings + extra

    @property
    def params(self) -> dict[str, float]:
        return {k: e.value for k, e in self.estimates.items()}

    @property
    def stderr(self) -> dict[str, float | None]:
        return {k: e.stderr for k, e in self.estimates.items()}

    @property
    def ci95(self) -> dict[str, tuple[float, float] | None]:
        return {k: e.ci95 for k, e in self.estimates.items()}

    def channel_params(self, label: str | None = None) -> dict[str, float]:
        """One channel's parameters under their plain names ('kd', not 'kd[R]'); ``params`` for a plain fit."""
        if not self.channels:
            return self.params
        if label not in self.channels:
            raise ValueError(f"this fit's channels are {', '.join(self.channels)}, not {label!r}")
        return Channels(self.channels).of(self.params, label)

    def channel_index(self, m) -> np.ndarray:
        """Each sample of ``m``'s index into ``channels`` (0 everywhere for a plain fit)."""
        return Channels(self.channels).index_of(m)

    def sample_params(self, m) -> dict[str, Any]:
        """Parameters for evaluating the model at each sample of ``m`` (per-channel ones as arrays over samples)."""
        if not self.channels:
            return self.params
        channels = Channels(self.channels, tuple({base_name(k) for k in self.params if k != base_name(k)}))
        return {k: np.asarray(v) for k, v in channels.per_sample(self.params, self.channel_index(m)).items()}

    def predict(self, m) -> np.ndarray:
        """The fitted model at every sample of ``m`` (in ``quantity``; each sample in its own channel)."""
        kept = self._fitted
        if kept is not None and kept[1] == self.params and _same_samples(kept[0], m):
            return kept[2]  # the solver's own (read-only): select judged 13 candidates, each with a program to load
        from .._models._names import model

        mod = model(self.components or self.model)
        params = {k: np.asarray(v, dtype=float) for k, v in self.sample_params(m).items()}
        f = np.asarray(evaluate_at_degrees(mod, params, m.theta_i, m.phi_i, m.theta_o, m.phi_o))
        return f * m.cos_theta_i if self.quantity == "intensity" else f

    @property
    def n_params(self) -> int:
        return sum(not e.fixed for e in self.estimates.values())

    def replace(self, **changes) -> FitResult:
        new = object.__new__(FitResult)
        new.__dict__.update(self.__dict__)  # every field set (frozen: object.__setattr__ in __init__)
        names = {name for name, _, _ in _fields_of(FitResult)}
        for k, v in changes.items():
            name = _ALIASES.get(k, k)
            if name not in names:
                raise TypeError(f"FitResult has no field {name}")
            object.__setattr__(new, name, v)
        return new

    def to_json(self) -> dict[str, Any]:
        out = {
            "model": self.model, "method": self.method, "converged": bool(self.converged), "message": self.message,
            "n_samples": int(self.n_samples), "quantity": self.quantity, "residual": self.residual,
            "params": {k: e.to_json() for k, e in self.estimates.items()},
            "rmse": _num(self.rmse), "rmse_rel": _num(self.rmse_rel), "unexplained": _num(self.unexplained),
            "cost": _num(self.cost),
            "aic": _num(self.aic), "bic": _num(self.bic), "chi2_dof": _num(self.chi2_dof),
            "n_params": self.n_params, "warnings": list(self.warnings), "source": self.source,
            "adequate": self.adequate, "noise": None if self.noise is None else self.noise.to_json(),
        }
        if self.channels:
            out["channels"] = list(self.channels)
        if self.correlation is not None:
            out["correlation"] = {"names": list(self.correlation_names),
                                  "matrix": [[_num(v) for v in row] for row in np.asarray(self.correlation)]}
        out.update({"components": self.components or self.model, "singular_values": list(self.singular_values),
                    "n_starts": self.n_starts, "steps": self.steps, "continuation": self.continuation,
                    "fixed": dict(self.fixed), "metadata": dict(self.metadata)})
        if self.energy is not None:
            out["energy"] = self.energy.to_json()
        if self.uncertainty is not None:
            out["uncertainty"] = self.uncertainty.to_json()
        if self.visual is not None:
            out["visual"] = self.visual.to_json()
        out["search"] = self.search
        if self.search == "thorough":
            out["basins"] = [dict(b) for b in self.basins]
        if self.posterior is not None:
            out.update(self.posterior.to_json())
        return out

    def to_json_text(self) -> str:
        return json.dumps(self.to_json(), indent=2, default=json_default)

    def summary(self) -> str:
        lines = [f"{self.model} ({self.method}, residual {self.residual}): "
                 f"{'converged' if self.converged else 'NOT converged'} — {self.message}"]
        for k, e in self.estimates.items():
            if e.fixed:
                lines.append(f"  {k:>10} = {e.value:.6g} (fixed)")
                continue
            se = "n/a" if e.stderr is None else f"{e.stderr:.3g}"
            ci = "" if e.ci95 is None else f"  95% [{e.ci95[0]:.6g}, {e.ci95[1]:.6g}]"
            lines.append(f"  {k:>10} = {e.value:.6g} ± {se}{ci}")
        relative = f"relative {self.rmse_rel:.4g}, " if self.relative_meaningful else ""
        lines.append(f"  rmse {self.rmse:.4g} ({self.quantity}), {relative}"
                     f"unexplained {100 * self.unexplained:.3g} % of the signal; "
                     + (f"AIC {self.aic:.6g}, BIC {self.bic:.6g}; " if math.isfinite(self.aic) else
                        "no AIC/BIC (not a likelihood fit); ") + f"{self.n_samples} samples")
        if self.noise is not None:
            lines.append(f"  {self.noise.describe()}")
        if self.adequate is not None or self.visual is not None:
            stat = {True: "the model describes the data", False: "the model does not describe the data",
                    None: "not judged"}[self.adequate]
            vis = "visually: not judged (no direction in the scene)" if self.visual is None else self.visual.describe()
            lines.append(f"  verdict: statistically, {stat}; {vis}")
        if self.posterior is not None and self.posterior.adjustment.get("stretch"):
            widest = sorted(self.posterior.adjustment["stretch"].items(), key=lambda kv: -kv[1])[:4]
            lines.append(f"  posterior widened to the robust errors ({', '.join(f'{k} x{v:.3g}' for k, v in widest)}): "
                         f"{self.posterior.adjustment['reason']}")
        if self.uncertainty is not None:
            keys = tuple(k for k in self.estimates if lobe_base(base_name(k)) not in ("kd", "ks"))
            lines.append(f"  {self.uncertainty.describe(keys)}")
        if self.search == "thorough":
            nonlinear = tuple(k for k in self.estimates if lobe_base(base_name(k)) not in ("kd", "ks"))
            lines.append(f"  {describe_basins(self.basins, nonlinear)}")
        if self.energy is not None and self.energy.plausible:
            lines.append(f"  {self.energy.verdict()}")
        lines += [f"  note: {w}" for w in self.warnings]
        return "\n".join(lines)


def _same_samples(a, b) -> bool:
    """Whether measurements ``a`` and ``b`` hold the same samples (directions and channels), in the same order."""
    if a is b:
        return True
    return len(a) == len(b) and a.channels == b.channels and all(
        np.array_equal(getattr(a, k), getattr(b, k)) for k in ("theta_i", "phi_i", "theta_o", "phi_o")) and (
        not a.channels or np.array_equal(a.channel_codes[1], b.channel_codes[1]))


_ALIASES = {"warnings": "_warnings", "energy": "_energy", "visual": "_visual", "fitted": "_fitted"}  # private fields


@functools.cache
def _fields_of(cls) -> tuple[tuple[str, Any, Any], ...]:
    """A dataclass's fields as (name, default, default factory or None), read once (a fit_many of 2000 problems
    built 8000 results, and ``dataclasses.fields`` on each was a tenth of its host time)."""
    return tuple((f.name, f.default, None if f.default_factory is dataclasses.MISSING else f.default_factory)
                 for f in dataclasses.fields(cls))


def _resolved(value: Any) -> Any:
    return value.value() if isinstance(value, Deferred) else value


def describe_basins(found: tuple[dict, ...], nonlinear: tuple[str, ...]) -> str:
    """One line for the summary: the basins, each by its nonlinear parameters and its cost against the fit's."""
    if not found:
        return "thorough search: no other optimum within 5 % of the best cost"
    parts = []
    for b in found:
        ps = ", ".join(f"{k} {b['params'][k]:.4g}" for k in nonlinear if k in b["params"])
        tag = " (the fit's)" if b["is_fit"] else ""
        parts.append(f"{ps}: cost {100 * b['cost_vs_fit']:+.2f} %{tag}")
    head = (f"thorough search: {len(found)} basin{'s' if len(found) > 1 else ''} within {100 * BASINS_NEAR:g} % of the best "
            "cost")
    lower = [b for b in found if not b["is_fit"] and b["cost_vs_fit"] < -1e-9]
    tail = ("; a lower one than the fit's exists: refit with --fix on its parameters to take it" if lower else "")
    return f"{head} — " + "; ".join(parts) + tail


def json_default(o):
    """brdffit's one JSON encoder for what ``json`` cannot write: NumPy scalars and arrays, paths."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")
