# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The one JSON writer of the package: strict JSON, never a bare NaN.

Every kpi.json, report JSON and ``--json`` file goes through :func:`dumps` / :func:`write_json`:
NaN and infinities become ``null`` (``json.dumps`` would write ``NaN``, which is not JSON and
which strict readers refuse), numpy scalars and arrays become Python numbers and lists, tuples
lists, paths strings; anything else that JSON cannot hold is refused (``TypeError`` naming its
type).
"""
from __future__ import annotations

import json
import math
from pathlib import Path, PurePath
from typing import Any, Optional, Tuple, Union

import numpy as np

__all__ = ["json_safe", "dumps", "write_json"]


def json_safe(obj: Any, digits: Optional[int] = None) -> Any:
    """A copy of ``obj`` that strict JSON can hold (see the module docstring).

    Parameters
    ----------
    obj : Any
        Dicts (keys as strings), lists, tuples, numbers, numpy values, strings, None, paths.
    digits : int or None, optional
        Round every float to this many significant digits (a smaller file); None: exact.

    Returns
    -------
    Any
        The JSON-ready copy.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return [json_safe(v, digits) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        if not math.isfinite(obj):
            return None
        return float(f"{float(obj):.{digits}g}") if digits else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, PurePath):
        return str(obj)
    return obj


def dumps(doc: Any, *, indent: Optional[int] = 2, sort_keys: bool = False,
          digits: Optional[int] = None,
          separators: Optional[Tuple[str, str]] = None) -> str:
    """``doc`` as strict JSON text (:func:`json_safe`, then ``allow_nan=False``).

    Parameters
    ----------
    doc : Any
        The document.
    indent : int or None, optional
        As for :func:`json.dumps` (None: one line).
    sort_keys : bool, optional
        Sort the keys of every object.
    digits : int or None, optional
        Significant digits of the floats (:func:`json_safe`).
    separators : tuple of str or None, optional
        As for :func:`json.dumps` (``(",", ":")``: the most compact).

    Returns
    -------
    str
        The JSON text (no trailing newline).

    Raises
    ------
    TypeError
        For a value JSON cannot hold (naming its type).
    """
    return json.dumps(json_safe(doc, digits), indent=indent, sort_keys=sort_keys,
                      separators=separators, allow_nan=False)


def write_json(path: Union[str, Path], doc: Any, **kwargs: Any) -> Path:
    """Write ``doc`` as strict JSON (:func:`dumps`, a final newline), parents created.

    Parameters
    ----------
    path : str or Path
        The file.
    doc : Any
        The document.
    **kwargs
        :func:`dumps`'s options.

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps(doc, **kwargs) + "\n")
    return out
