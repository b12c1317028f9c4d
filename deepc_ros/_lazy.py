# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Lazy re-export for the subpackages' ``__init__`` (PEP 562), written once.

A subpackage names its public names and the module defining each; importing the subpackage
stays cheap, and a name's module is imported on first use (``from deepc_ros.control import
DataModel`` imports ``deepc_ros.control.model`` only).
"""
from __future__ import annotations

import importlib
import sys
from typing import Any, Callable, List, Mapping, Tuple


def lazy_loader(package: str, exports: Mapping[str, str]
                ) -> Tuple[Callable[[str], Any], Callable[[], List[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package with lazy re-exports.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Public name -> the package's module that defines it.

    Returns
    -------
    tuple of callable
        ``(__getattr__, __dir__)`` for the package's namespace.
    """
    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)  # later lookups skip this function
        return value

    def __dir__() -> List[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
