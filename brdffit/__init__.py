"""brdffit: fit reflectance models to measured goniometric data, in JAX.

Importing brdffit turns on JAX's 64-bit mode (``jax_enable_x64``): fits and
their uncertainties are computed in float64 unless float32 is asked for
explicitly (pass float32 arrays, or ``dtype="float32"`` where offered).
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

from ._fresnel import fresnel as fresnel  # noqa: E402
from ._geometry import Geometry as Geometry, direction as direction, half_vector as half_vector  # noqa: E402
from ._io import load as load, save as save  # noqa: E402
from ._materials import MATERIALS as MATERIALS, Material as Material, matched_widths as matched_widths  # noqa: E402
from ._measurements import (  # noqa: E402
    MeasurementError as MeasurementError,
    Measurements as Measurements,
    MeasurementWarning as MeasurementWarning,
)
from ._models import (  # noqa: E402
    COMPONENTS as COMPONENTS,
    PRESETS as PRESETS,
    Model as Model,
    ModelError as ModelError,
    model as model,
)
from ._parameters import Parameter as Parameter  # noqa: E402
from ._phong import d_phong as d_phong, phong_lobe as phong_lobe  # noqa: E402
from ._schlick import schlick as schlick  # noqa: E402
from ._synth import synthesize as synthesize  # noqa: E402
from ._torrance_sparrow import d_gaussian as d_gaussian  # noqa: E402
from ._trowbridge_reitz import d_trowbridge_reitz as d_trowbridge_reitz  # noqa: E402
from ._v_groove import g_v_groove as g_v_groove  # noqa: E402
from ._lsq import fit as fit, fit_many as fit_many  # noqa: E402
from ._results import FitError as FitError, FitResult as FitResult, ParameterEstimate as ParameterEstimate  # noqa: E402
from ._mcmc import de_moves as de_moves, fit_mcmc as fit_mcmc  # noqa: E402
from ._priors import DEFAULT_PRIORS as DEFAULT_PRIORS, Prior as Prior  # noqa: E402
from ._compare import Comparison as Comparison, compare as compare  # noqa: E402
from ._select import Selection as Selection, candidates as candidates, select as select  # noqa: E402
from ._export import to_mitsuba_dict as to_mitsuba_dict, to_mitsuba_xml as to_mitsuba_xml, to_plain_json as to_plain_json  # noqa: E402
