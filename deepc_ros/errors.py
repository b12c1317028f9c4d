"""The package's configuration error, in a module of its own so that every module can raise it.

``deepc_ros.config`` re-exports it (``from deepc_ros.config import ConfigError`` keeps working);
it lives here so that modules which ``config`` itself imports (``deepc_ros.methods``) can raise
it without an import circle.
"""
from __future__ import annotations

__all__ = [
    "ConfigError",
]


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the value and what is expected."""
