"""brdffit: fit reflectance models to measured goniometric data, in JAX.

Importing brdffit turns on JAX's 64-bit mode (``jax_enable_x64``): fits and
their uncertainties are computed in float64 unless float32 is asked for
explicitly (pass float32 arrays, or ``dtype="float32"`` where offered).

``import brdffit`` itself is cheap: the public names load their modules (and JAX) on first use,
so that ``brdffit --help`` and argument errors answer without importing JAX.
"""

import os as _os
import sys as _sys
from importlib import import_module as _import_module
from typing import TYPE_CHECKING

if "jax" in _sys.modules:  # imported before brdffit: switch it on now
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:  # JAX reads this when it is first imported, which brdffit's modules do
    _os.environ["JAX_ENABLE_X64"] = "1"

from ._version import __version__ as __version__

_EXPORTS = {
    "Comparison": "._analysis._compare",
    "compare": "._analysis._compare",
    "Selection": "._analysis._select",
    "candidates": "._analysis._select",
    "select": "._analysis._select",
    "load": "._data._io",
    "save": "._data._io",
    "MATERIALS": "._data._materials",
    "Material": "._data._materials",
    "matched_widths": "._data._materials",
    "MeasurementError": "._data._measurements",
    "Measurements": "._data._measurements",
    "MeasurementWarning": "._data._measurements",
    "synthesize": "._data._synth",
    "Region": "._data._scene",
    "Scene": "._data._scene",
    "SceneError": "._data._scene",
    "Visual": "._judge._visual",
    "visual_verdict": "._judge._visual",
    "Rendered": "._judge._rendered",
    "rendered_verdict": "._judge._rendered",
    "fit": "._judge._api",
    "fit_many": "._judge._lsq",
    "de_moves": "._judge._mcmc",
    "fit_mcmc": "._judge._mcmc",
    "DEFAULT_PRIORS": "._fit._priors",
    "Prior": "._fit._priors",
    "Diagnostics": "._fit._results",
    "FitError": "._fit._results",
    "FitResult": "._fit._results",
    "ParameterEstimate": "._fit._results",
    "Posterior": "._fit._results",
    "Family": "._models._family",
    "families": "._models._family",
    "family_of": "._models._family",
    "COMPONENTS": "._models._model",
    "PRESETS": "._models._model",
    "Model": "._models._model",
    "ModelError": "._models._model",
    "model": "._models._names",
    "Parameter": "._models._parameters",
    "gltf_brdf": "._models._renderers._gltf",
    "materialx_brdf": "._models._renderers._materialx",
    "principled_brdf": "._models._renderers._principled",
    "Departure": "._report._export",
    "mitsuba_departure": "._report._export",
    "to_mitsuba_dict": "._report._export",
    "to_mitsuba_xml": "._report._export",
    "to_plain_json": "._report._export",
    "export": "._report._export_renderers",
    "Deviation": "._report._targets",
    "ExportRefused": "._report._targets",
    "Target": "._report._targets",
    "deviation": "._report._targets",
    "to_target": "._report._targets",
    "d_beckmann": "._terms._beckmann",
    "fresnel": "._terms._fresnel",
    "fresnel_conductor": "._terms._fresnel_conductor",
    "Geometry": "._terms._geometry",
    "direction": "._terms._geometry",
    "half_vector": "._terms._geometry",
    "d_phong": "._terms._phong",
    "phong_lobe": "._terms._phong",
    "schlick": "._terms._schlick",
    "g_smith": "._terms._smith",
    "g_smith_correlated": "._terms._smith",
    "d_gaussian": "._terms._torrance_sparrow",
    "d_trowbridge_reitz": "._terms._trowbridge_reitz",
    "d_trowbridge_reitz_aniso": "._terms._trowbridge_reitz",
    "g_v_groove": "._terms._v_groove",
}

__all__ = sorted(_EXPORTS)  # the public API; each name loads its module on first use


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'brdffit' has no attribute {name!r}")
    value = getattr(_import_module(module, __name__), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:
    from ._analysis._compare import Comparison as Comparison
    from ._analysis._compare import compare as compare
    from ._analysis._select import Selection as Selection
    from ._analysis._select import candidates as candidates
    from ._analysis._select import select as select
    from ._data._io import load as load
    from ._data._io import save as save
    from ._data._materials import MATERIALS as MATERIALS
    from ._data._materials import Material as Material
    from ._data._materials import matched_widths as matched_widths
    from ._data._measurements import MeasurementError as MeasurementError
    from ._data._measurements import Measurements as Measurements
    from ._data._measurements import MeasurementWarning as MeasurementWarning
    from ._data._scene import Region as Region
    from ._data._scene import Scene as Scene
    from ._data._scene import SceneError as SceneError
    from ._data._synth import synthesize as synthesize
    from ._fit._priors import DEFAULT_PRIORS as DEFAULT_PRIORS
    from ._fit._priors import Prior as Prior
    from ._fit._results import Diagnostics as Diagnostics
    from ._fit._results import FitError as FitError
    from ._fit._results import FitResult as FitResult
    from ._fit._results import ParameterEstimate as ParameterEstimate
    from ._fit._results import Posterior as Posterior
    from ._judge._api import fit as fit
    from ._judge._lsq import fit_many as fit_many
    from ._judge._mcmc import de_moves as de_moves
    from ._judge._mcmc import fit_mcmc as fit_mcmc
    from ._judge._rendered import Rendered as Rendered
    from ._judge._rendered import rendered_verdict as rendered_verdict
    from ._judge._visual import Visual as Visual
    from ._judge._visual import visual_verdict as visual_verdict
    from ._models._family import Family as Family
    from ._models._family import families as families
    from ._models._family import family_of as family_of
    from ._models._model import COMPONENTS as COMPONENTS
    from ._models._model import PRESETS as PRESETS
    from ._models._model import Model as Model
    from ._models._model import ModelError as ModelError
    from ._models._names import model as model
    from ._models._parameters import Parameter as Parameter
    from ._models._renderers._gltf import gltf_brdf as gltf_brdf
    from ._models._renderers._materialx import materialx_brdf as materialx_brdf
    from ._models._renderers._principled import principled_brdf as principled_brdf
    from ._report._export import Departure as Departure
    from ._report._export import mitsuba_departure as mitsuba_departure
    from ._report._export import to_mitsuba_dict as to_mitsuba_dict
    from ._report._export import to_mitsuba_xml as to_mitsuba_xml
    from ._report._export import to_plain_json as to_plain_json
    from ._report._export_renderers import export as export
    from ._report._targets import Deviation as Deviation
    from ._report._targets import ExportRefused as ExportRefused
    from ._report._targets import Target as Target
    from ._report._targets import deviation as deviation
    from ._report._targets import to_target as to_target
    from ._terms._beckmann import d_beckmann as d_beckmann
    from ._terms._fresnel import fresnel as fresnel
    from ._terms._fresnel_conductor import fresnel_conductor as fresnel_conductor
    from ._terms._geometry import Geometry as Geometry
    from ._terms._geometry import direction as direction
    from ._terms._geometry import half_vector as half_vector
    from ._terms._phong import d_phong as d_phong
    from ._terms._phong import phong_lobe as phong_lobe
    from ._terms._schlick import schlick as schlick
    from ._terms._smith import g_smith as g_smith
    from ._terms._smith import g_smith_correlated as g_smith_correlated
    from ._terms._torrance_sparrow import d_gaussian as d_gaussian
    from ._terms._trowbridge_reitz import d_trowbridge_reitz as d_trowbridge_reitz
    from ._terms._trowbridge_reitz import d_trowbridge_reitz_aniso as d_trowbridge_reitz_aniso
    from ._terms._v_groove import g_v_groove as g_v_groove
