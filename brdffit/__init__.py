"""brdffit: fit reflectance models to measured goniometric data, in JAX.

Importing brdffit turns on JAX's 64-bit mode (``jax_enable_x64``): fits and
their uncertainties are computed in float64 unless float32 is asked for
explicitly (pass float32 arrays, or ``dtype="float32"`` where offered).
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._fresnel import fresnel as fresnel
from ._geometry import Geometry as Geometry, direction as direction, half_vector as half_vector
from ._models import (
    COMPONENTS as COMPONENTS,
    PRESETS as PRESETS,
    Model as Model,
    ModelError as ModelError,
    model as model,
)
from ._parameters import Parameter as Parameter
from ._phong import d_phong as d_phong, phong_lobe as phong_lobe
from ._schlick import schlick as schlick
from ._torrance_sparrow import d_gaussian as d_gaussian
from ._trowbridge_reitz import d_trowbridge_reitz as d_trowbridge_reitz
from ._v_groove import g_v_groove as g_v_groove

__version__ = "0.1.0"
