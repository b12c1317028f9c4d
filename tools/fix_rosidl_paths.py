# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Point the ROS wheels' rosidl Python-generator CMake exports at this interpreter's headers.

The message wheels (``ros-std-msgs`` ...) install
``share/<pkg>/cmake/*__rosidl_generator_pyExport.cmake`` files whose
``INTERFACE_INCLUDE_DIRECTORIES`` name the Python and numpy include folders of the machine that
built the wheels (``/opt/python/cpXY-cpXY/include/pythonX.Y`` and numpy's include folder below
it). A package that generates messages against them (``deepc_ros_interfaces``) fails at CMake's
generate step on any other machine. This rewrites those two kinds of entries to
``sysconfig.get_paths()["include"]`` and ``numpy.get_include()`` of the running interpreter;
every other entry stays. Running it again changes nothing (idempotent).

    python tools/fix_rosidl_paths.py [--prefix PREFIX]   # default: sys.prefix (the venv)
"""
from __future__ import annotations

import argparse
import re
import sys
import sysconfig
from pathlib import Path
from typing import List, Optional, Sequence

_PROPERTY_RE = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')
_PYTHON_INCLUDE_RE = re.compile(r"/include/python\d+\.\d+[a-z]*$")
_NUMPY_INCLUDE_RE = re.compile(r"/numpy/(?:_core|core)/include$")


def rewrite_include_dirs(text: str, python_include: str, numpy_include: str) -> str:
    """Rewrite the Python and numpy include folders in a CMake export file's text.

    Parameters
    ----------
    text : str
        Content of a ``*__rosidl_generator_pyExport.cmake`` file.
    python_include : str
        The folder holding ``Python.h`` of the interpreter that will build.
    numpy_include : str
        ``numpy.get_include()`` of that interpreter.

    Returns
    -------
    str
        The text with every ``INTERFACE_INCLUDE_DIRECTORIES`` entry that ends in
        ``/include/pythonX.Y`` or ``/numpy/_core/include`` replaced; the rest unchanged.
    """
    def entries(match: "re.Match[str]") -> str:
        out: List[str] = []
        for entry in match.group(2).split(";"):
            if _PYTHON_INCLUDE_RE.search(entry):
                entry = python_include
            elif _NUMPY_INCLUDE_RE.search(entry):
                entry = numpy_include
            out.append(entry)
        return match.group(1) + ";".join(out) + match.group(3)

    return _PROPERTY_RE.sub(entries, text)


def fix_prefix(prefix: Path, python_include: Optional[str] = None,
               numpy_include: Optional[str] = None) -> List[Path]:
    """Rewrite every rosidl Python-generator export file below ``prefix/share``.

    Parameters
    ----------
    prefix : pathlib.Path
        The install prefix of the wheels (the venv).
    python_include, numpy_include : str, optional
        Replacement folders; default: those of the running interpreter.

    Returns
    -------
    list of pathlib.Path
        The files that changed (empty when all were already right).

    Raises
    ------
    FileNotFoundError
        If ``prefix/share`` does not exist, or a replacement folder does not exist.
    """
    share = prefix / "share"
    if not share.is_dir():
        raise FileNotFoundError(f"{share}: no such folder (expected the prefix of the ROS wheels)")
    if python_include is None:
        python_include = sysconfig.get_paths()["include"]
    if numpy_include is None:
        import numpy  # only here: the module must import without numpy for --help
        numpy_include = numpy.get_include()
    for folder in (python_include, numpy_include):
        if not Path(folder).is_dir():
            raise FileNotFoundError(f"{folder}: no such include folder")
    changed = []
    for path in sorted(share.glob("*/cmake/*__rosidl_generator_pyExport.cmake")):
        text = path.read_text(encoding="utf-8")
        new = rewrite_include_dirs(text, python_include, numpy_include)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(path)
    return changed


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: rewrite the export files of a prefix, print how many changed.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 if the prefix or an include folder is missing.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix),
                        help="install prefix of the ROS wheels (default: sys.prefix)")
    args = parser.parse_args(argv)
    try:
        changed = fix_prefix(args.prefix)
    except FileNotFoundError as exc:
        print(f"fix_rosidl_paths: {exc}", file=sys.stderr)
        return 2
    print(f"fix_rosidl_paths: {len(changed)} export file(s) rewritten below {args.prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main())
