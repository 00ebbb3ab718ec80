"""brdffit: fit reflectance models to measured goniometric data, in JAX.

Importing brdffit turns on JAX's 64-bit mode (``jax_enable_x64``): fits and
their uncertainties are computed in float64 unless float32 is asked for
explicitly (pass float32 arrays, or ``dtype="float32"`` where offered).
"""

from importlib import metadata as _metadata

import jax as _jax

_jax.config.update("jax_enable_x64", True)

try:
    __version__ = _metadata.version("brdffit")  # one place: pyproject.toml
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

from ._analysis._compare import Comparison as Comparison  # noqa: E402
from ._analysis._compare import compare as compare
from ._analysis._select import Selection as Selection  # noqa: E402
from ._analysis._select import candidates as candidates
from ._analysis._select import select as select
from ._data._io import load as load  # noqa: E402
from ._data._io import save as save
from ._data._materials import MATERIALS as MATERIALS  # noqa: E402
from ._data._materials import Material as Material
from ._data._materials import matched_widths as matched_widths
from ._data._measurements import MeasurementError as MeasurementError  # noqa: E402
from ._data._measurements import Measurements as Measurements
from ._data._measurements import MeasurementWarning as MeasurementWarning
from ._data._synth import synthesize as synthesize  # noqa: E402
from ._fit._api import fit as fit  # noqa: E402
from ._fit._lsq import fit_many as fit_many  # noqa: E402
from ._fit._mcmc import de_moves as de_moves  # noqa: E402
from ._fit._mcmc import fit_mcmc as fit_mcmc
from ._fit._priors import DEFAULT_PRIORS as DEFAULT_PRIORS  # noqa: E402
from ._fit._priors import Prior as Prior
from ._fit._results import Diagnostics as Diagnostics
from ._fit._results import FitError as FitError  # noqa: E402
from ._fit._results import FitResult as FitResult
from ._fit._results import ParameterEstimate as ParameterEstimate
from ._fit._results import Posterior as Posterior
from ._models._model import COMPONENTS as COMPONENTS  # noqa: E402
from ._models._model import PRESETS as PRESETS
from ._models._model import Model as Model
from ._models._model import ModelError as ModelError
from ._models._model import model as model
from ._models._parameters import Parameter as Parameter  # noqa: E402
from ._report._export import Departure as Departure  # noqa: E402
from ._report._export import mitsuba_departure as mitsuba_departure
from ._report._export import to_mitsuba_dict as to_mitsuba_dict
from ._report._export import to_mitsuba_xml as to_mitsuba_xml
from ._report._export import to_plain_json as to_plain_json
from ._terms._beckmann import d_beckmann as d_beckmann  # noqa: E402
from ._terms._fresnel import fresnel as fresnel  # noqa: E402
from ._terms._fresnel_conductor import fresnel_conductor as fresnel_conductor  # noqa: E402
from ._terms._geometry import Geometry as Geometry  # noqa: E402
from ._terms._geometry import direction as direction
from ._terms._geometry import half_vector as half_vector
from ._terms._phong import d_phong as d_phong  # noqa: E402
from ._terms._phong import phong_lobe as phong_lobe
from ._terms._schlick import schlick as schlick  # noqa: E402
from ._terms._smith import g_smith as g_smith  # noqa: E402
from ._terms._smith import g_smith_correlated as g_smith_correlated
from ._terms._torrance_sparrow import d_gaussian as d_gaussian  # noqa: E402
from ._terms._trowbridge_reitz import d_trowbridge_reitz as d_trowbridge_reitz  # noqa: E402
from ._terms._trowbridge_reitz import d_trowbridge_reitz_aniso as d_trowbridge_reitz_aniso
from ._terms._v_groove import g_v_groove as g_v_groove  # noqa: E402
