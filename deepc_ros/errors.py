# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The package's configuration error, in a module of its own so that every module can raise it.

``deepc_ros.config`` re-exports it (``from deepc_ros.config import ConfigError`` keeps working);
it lives here so that modules which ``config`` itself imports (``deepc_ros.methods``) can raise
it without an import circle.
"""
from __future__ import annotations

import os

__all__ = [
    "ConfigError", "os_error_text",
]


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the value and what is expected."""


def os_error_text(exc: OSError) -> str:
    """``PATH: REASON`` of an operating-system error (a file that cannot be read or written).

    For a one-line message instead of a traceback.

    Parameters
    ----------
    exc : OSError
        The error (``PermissionError``, ``FileNotFoundError``, ``IsADirectoryError`` ...).

    Returns
    -------
    str
        The file it names (both for a rename), then the reason in lower case, e.g.
        ``out/kpi.json: permission denied``.
    """
    reason = (exc.strerror or str(exc) or type(exc).__name__).lower()
    if exc.filename is None:
        return reason
    where = str(exc.filename)
    if isinstance(exc, FileExistsError) and not os.path.isdir(where):
        reason += " (a file where a folder is expected)"  # mkdir of an output folder
    if getattr(exc, "filename2", None) is not None:
        where += f" -> {exc.filename2}"
    return f"{where}: {reason}"
