"""brdffit's version, from its installed metadata (one place: pyproject.toml)."""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("brdffit")
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
