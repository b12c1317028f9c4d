# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The package's configuration error, in a module of its own so that every module can raise it.

``deepc_ros.config`` re-exports it (``from deepc_ros.config import ConfigError`` keeps working);
it lives here so that modules which ``config`` itself imports (``deepc_ros.control.methods``) can
raise
it without an import circle.
"""
from __future__ import annotations

import difflib
import os
from typing import Iterable

__all__ = [
    "ConfigError", "os_error_text", "unknown_key",
]


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the value and what is expected."""


def unknown_key(where: str, key: str, known: Iterable[str], what: str = "", more: str = "",
                list_known: bool = True) -> ConfigError:
    """The one error for a key that is not a setting: its name, the closest known one, the rest.

    Used for config files (:func:`deepc_ros.config.build`) and node parameters alike.

    Parameters
    ----------
    where : str
        The source (a file, ``the command line``), as the message's prefix.
    key : str
        The unknown key, as the user wrote it (dotted inside nested settings).
    known : iterable of str
        The keys that exist there.
    what : str, optional
        What the keys belong to, e.g. ``for node controller``.
    more : str, optional
        The other unknown keys, if any (``and 1 more: x``).
    list_known : bool, optional
        End with every known key (False where they are too many: a node's parameters).

    Returns
    -------
    ConfigError
        ``WHERE: unknown key 'KEY' WHAT; did you mean 'CLOSE'? (MORE) (expected one of ...)``.
    """
    known = sorted(known)
    close = difflib.get_close_matches(key.rsplit(".", 1)[-1], known, n=1)
    text = f"{where}: unknown key {key!r}{' ' + what if what else ''}"
    text += f"; did you mean {close[0]!r}?" if close else ""
    text += f" ({more})" if more else ""
    text += f" (expected one of {', '.join(known)})" if list_known else ""
    return ConfigError(text)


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
