"""What every model component shares: the parameters' mapping, the component base, the model's error."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import ClassVar

from jax import Array

from ._parameters import Parameter

Params = Mapping[str, Array]
OFFSET = "offset"  # a linear_basis key: the part of the value with no free amplitude (brdffit._models._presets)


class ModelError(ValueError):
    """An unknown or inconsistent model name; the message lists the valid ones."""


@dataclasses.dataclass(frozen=True)
class Component:
    name: ClassVar[str]
    parameters: ClassVar[tuple[Parameter, ...]] = ()
