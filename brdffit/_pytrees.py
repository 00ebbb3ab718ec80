"""Frozen dataclasses as JAX pytrees (:func:`jax.tree_util.register_dataclass`): the package's containers of arrays
(a problem's data, its geometry, a solve's result) and of static configuration (a fit's Spec).

A field is a leaf, or a pytree of leaves, unless declared :func:`static`: a static field belongs to the tree's
structure, so it is a compile-time constant and part of a jitted function's cache key. These were equinox Modules;
importing equinox cost a warm ``brdffit fit`` 0.13 s, and only tracing (optimistix's solvers) needs it."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

T = TypeVar("T", bound=type)


def static(**kwargs: Any) -> Any:
    """A field of the tree's structure, not a leaf (a name, a count, a Model): ``dataclasses.field`` keywords."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree(cls: T) -> T:
    """``cls`` as a frozen dataclass registered with JAX: its fields the leaves, its :func:`static` ones the
    structure. A subclass is a pytree only if it is decorated too (JAX's registry is by exact type)."""
    return jax.tree_util.register_dataclass(dataclasses.dataclass(frozen=True)(cls))
