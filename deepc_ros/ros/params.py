# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Parameters of the nodes and the tools: one YAML loader, one params-file reader, one writer.

Without rclpy, so that the nodes (``deepc_ros/nodes``), ``deepc-ros evaluate --params-file``,
the zones (``deepc_ros/ros/zones.py``) and the tests read parameters the same way:

* :func:`load_yaml`: a YAML mapping, with a clear error for a missing, malformed or non-mapping
  file (the study's ``--config`` and every params file).
* :func:`params_for_node`: what a ROS 2 params file gives one node, with rcl's matching rules for
  the node keys (:func:`node_key_matches`: ``/**``, ``/ns/name``, ``*``, ``**``, nested
  namespaces), later sections winning; :func:`flatten` / :func:`nest` convert between the nested
  mapping of a file and dotted parameter names (``reference.day_setpoint``).
* :func:`params_file_text` writes every params file: the zones' (``deepc-ros zones``) and the
  nodes' generated, commented ones (:func:`deepc_ros.ros.node_params.render`).

The node-params dataclasses, the ROS parameters declared from their fields and the params files
generated from them (``deepc-ros params --write config/``) are :mod:`deepc_ros.ros.node_params`'s.
"""
from __future__ import annotations

import functools
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import yaml

from deepc_ros.errors import ConfigError

__all__ = [
    "ROS_PARAMETERS", "load_yaml", "check_params_file", "flatten", "nest", "parse_value",
    "parse_assignment", "node_key_matches", "params_file_sections", "params_for_node",
    "params_files", "node_params_files", "origin_of", "explain_start_error", "Param",
    "yaml_scalar", "params_file_text",
]

PathLike = Union[str, Path]
#: The key of a node's section in a ROS 2 params file.
ROS_PARAMETERS = "ros__parameters"


# --------------------------------------------------------------------------------------------
# YAML files
# --------------------------------------------------------------------------------------------

def load_yaml(path: PathLike, what: str = "config file", allow_empty: bool = True,
              expected: str = "a mapping at top level") -> Dict[str, Any]:
    """Read a YAML mapping.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        How error messages name the file (``"config file"``, ``"params file"``).
    allow_empty : bool
        An empty file is an empty mapping (else it is an error like any non-mapping).
    expected : str
        What the top level must be, for the error message.

    Returns
    -------
    dict
        The mapping.

    Raises
    ------
    ConfigError
        The file is missing, not valid YAML (or not UTF-8) or not a mapping.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{what} {str(path)!r} not found")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid YAML: {exc}") from None
    if data is None and allow_empty:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{what} {str(path)!r}: expected {expected}, got {type(data).__name__}")
    return data


def check_params_file(path: PathLike) -> None:
    """Raise ConfigError unless ``path`` is a YAML mapping.

    Checked before rcl parses it, whose error is obscure.

    Parameters
    ----------
    path : str or Path
        A ``--params-file``.

    Raises
    ------
    ConfigError
        Naming the file: missing, not YAML or not a mapping of node names.
    """
    load_yaml(path, "params file", allow_empty=False,
              expected=f"a mapping of node names to {ROS_PARAMETERS!r}")


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested mapping -> dotted names: ``{"osqp": {"eps_abs": 1}}`` -> ``{"osqp.eps_abs": 1}``.

    Parameters
    ----------
    mapping : Mapping
        Nested parameters (as in a params file).
    prefix : str
        Put before every name.

    Returns
    -------
    dict
        Dotted name -> value (lists stay values).
    """
    out: Dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def nest(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """Dotted names -> nested mapping, the inverse of :func:`flatten` (mixed forms allowed).

    Parameters
    ----------
    flat : Mapping
        ``{"reference.day_setpoint": 20}``, or partly nested values.

    Returns
    -------
    dict
        ``{"reference": {"day_setpoint": 20}}``.

    Raises
    ------
    ConfigError
        A dotted name runs through a plain value (``tini.x`` beside ``tini``).
    """
    out: Dict[str, Any] = {}
    for key, value in flatten(flat).items():
        parts = str(key).split(".")
        target = out
        for part in parts[:-1]:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ConfigError(f"parameter {key!r} conflicts with a plain value {part!r}")
        if isinstance(target.get(parts[-1]), dict):
            raise ConfigError(f"parameter {key!r} conflicts with the group {parts[-1]!r}")
        target[parts[-1]] = value
    return out


def parse_value(text: str) -> Any:
    """A ``-p NAME:=VALUE`` value as rcl reads it: YAML, and ``1e-5`` a number (PyYAML: a string).

    Parameters
    ----------
    text : str
        The text after ``:=``.

    Returns
    -------
    Any
        The value.
    """
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def parse_assignment(item: str) -> Tuple[str, Any]:
    """``"NAME:=VALUE"`` (or ``NAME=VALUE``) -> (name, value as :func:`parse_value` reads it).

    Parameters
    ----------
    item : str
        One ``-p`` argument.

    Returns
    -------
    tuple
        (name, value).

    Raises
    ------
    ConfigError
        Not of the form NAME:=VALUE.
    """
    name, sep, text = item.partition(":=")
    if not sep:
        name, sep, text = item.partition("=")
    if not sep or not name.strip():
        raise ConfigError(f"-p {item!r}: expected NAME:=VALUE")
    return name.strip(), parse_value(text)


# --------------------------------------------------------------------------------------------
# Params files: rcl's node keys
# --------------------------------------------------------------------------------------------

def node_key_matches(key: str, node: str) -> bool:
    """Whether a params file's node key selects the node with fully qualified name ``node``.

    As rcl matches them: ``*`` is one name token, ``**`` any number of tokens, and a key without
    a leading ``/`` is taken from the root (``plant`` selects ``/plant`` only).

    Parameters
    ----------
    key : str
        ``/**``, ``/zone_02/plant``, ``/*/plant``, ``plant``...
    node : str
        Fully qualified node name, e.g. ``/zone_02/plant``.

    Returns
    -------
    bool
        True if the section applies to the node.
    """
    key = key if key.startswith("/") else "/" + key
    pattern = ""
    for part in key.strip("/").split("/"):
        if part == "**":
            pattern += "(/[^/]+)*"
        else:
            pattern += "/" + "[^/]+".join(re.escape(x) for x in part.split("*"))
    return re.fullmatch(pattern or "/", node) is not None


def params_file_sections(path: PathLike) -> Tuple[Tuple[str, Dict[str, Any]], ...]:
    """The sections of a params file: (node key, dotted name -> value), in file order.

    The nested form ``namespace: {node: {ros__parameters: ...}}`` gives the key
    ``namespace/node``. A missing or unreadable file has no sections (:func:`check_params_file`
    reports it).

    Parameters
    ----------
    path : str or Path
        A ``--params-file``.

    Returns
    -------
    tuple
        ((node key, parameters), ...).
    """
    try:
        stat = Path(path).stat()
    except OSError:
        return ()
    return _sections_cached(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=32)
def _sections_cached(path: str, _mtime_ns: int, _size: int
                     ) -> Tuple[Tuple[str, Dict[str, Any]], ...]:
    sections: List[Tuple[str, Dict[str, Any]]] = []

    def walk(mapping: Any, node_key: str) -> None:
        if not isinstance(mapping, Mapping):
            return
        for key, value in mapping.items():
            if key == ROS_PARAMETERS and isinstance(value, Mapping):
                sections.append((node_key, flatten(value)))
            else:
                walk(value, f"{node_key.rstrip('/')}/{key}" if node_key else str(key))

    try:
        walk(load_yaml(path, "params file"), "")
    except ConfigError:
        pass  # check_params_file reports unreadable files
    return tuple(sections)


def params_for_node(path: PathLike, node: Optional[str] = None) -> Dict[str, Any]:
    """Dotted name -> value of what a params file gives one node.

    Parameters
    ----------
    path : str or Path
        A ``--params-file``.
    node : str, optional
        Fully qualified node name (``/zone_02/plant``); None: every section.

    Returns
    -------
    dict
        The ``ros__parameters`` of every section whose key selects the node, later ones winning.
    """
    out: Dict[str, Any] = {}
    for key, params in params_file_sections(path):
        if node is None or node_key_matches(key, node):
            out.update(params)
    return out


def params_files(args: Optional[Iterable[str]]) -> List[str]:
    """The files given with ``--params-file`` inside ``--ros-args`` of a command line.

    Parameters
    ----------
    args : iterable of str, optional
        A command line (``sys.argv`` or a node's ``cli_args``).

    Returns
    -------
    list of str
        The files, in order.
    """
    files: List[str] = []
    in_ros = False
    items = list(args or [])
    for i, arg in enumerate(items):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file" and i + 1 < len(items):
            files.append(items[i + 1])
    return files


def node_params_files(cli_args: Optional[Iterable[str]] = None) -> List[str]:
    """The params files a node was started with: its own ``cli_args`` and the process's.

    Parameters
    ----------
    cli_args : iterable of str, optional
        The node's own arguments.

    Returns
    -------
    list of str
        The files, the node's own first.
    """
    return params_files(cli_args) + params_files(sys.argv)


def origin_of(name: str, files: Iterable[str], node: Optional[str] = None) -> str:
    """Where parameter ``name`` of a node was set.

    The last params file that sets it, else the command line.

    Parameters
    ----------
    name : str
        Dotted parameter name.
    files : iterable of str
        The node's params files.
    node : str, optional
        Its fully qualified name (None: any node).

    Returns
    -------
    str
        ``"params file 'FILE'"`` or ``"the command line"``.
    """
    found = [f for f in files if name in params_for_node(f, node)]
    return f"params file {found[-1]!r}" if found else "the command line"


def explain_start_error(exc: BaseException, files: Iterable[str],
                        node: Optional[str] = None) -> str:
    """A start-up error with the params file that set the parameter it names, if any.

    Parameters
    ----------
    exc : BaseException
        The error.
    files : iterable of str
        The node's params files.
    node : str, optional
        Its fully qualified name, when known.

    Returns
    -------
    str
        The message, prefixed with ``params file 'FILE':`` (and a space) when a file set a
        named key.
    """
    text = str(exc)
    if "params file" in text or text.startswith("the command line:"):
        return text  # it names its origin already
    files = list(files)
    for name in re.findall(r"'([A-Za-z_][\w.]*)'|\b([A-Za-z_][\w.]*)=", text):
        key = name[0] or name[1]
        for f in reversed(files):
            if key in params_for_node(f, node):
                return f"params file {f!r}: {text}"
    return text


# --------------------------------------------------------------------------------------------
# Writing params files
# --------------------------------------------------------------------------------------------

#: The column where a parameter's trailing comment starts, and the longest line: a longer
#: comment goes above its parameter, wrapped.
COMMENT_COLUMN = 34
LINE_WIDTH = 100


@dataclass(frozen=True)
class Param:
    """One entry of a params file as :func:`params_file_text` writes it.

    Attributes
    ----------
    key : str
        Dotted name in the node's section (``weather.ambient_mean``); its depth is its
        indentation. Empty for a comment line.
    value : object, optional
        The value (None: ``key:`` with no value).
    doc : str, optional
        Comment: trailing, or above the entry when the line would be too long; the text of a
        comment line.
    group : bool, optional
        The key opens a nested mapping (its entries follow with deeper keys).
    in_file : bool, optional
        False: the entry is written commented out (documented, not set).
    depth : int, optional
        Indentation of a comment line (keys take theirs from their dots).
    """

    key: str
    value: Any = None
    doc: str = ""
    group: bool = False
    in_file: bool = True
    depth: int = 0


def yaml_scalar(value: Any) -> str:
    """A value as one line of YAML (flow style: lists as ``[a, b]``).

    Parameters
    ----------
    value : object
        A bool, number, string, None, or a list or tuple of them.

    Returns
    -------
    str
        Its YAML text (``""`` for the empty string).
    """
    if isinstance(value, str) and value == "":
        return '""'
    if isinstance(value, tuple):
        value = list(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
    return text[:-4].rstrip() if text.endswith("\n...") else text.removesuffix("...").strip()


def _entries(values: Mapping[str, Any], prefix: str = "") -> List[Param]:
    """The entries of a (nested or dotted) mapping, nested mappings as groups."""
    out: List[Param] = []
    for key, value in nest(values).items():
        if isinstance(value, Mapping):
            out.append(Param(f"{prefix}{key}", group=True))
            out += _entries(value, f"{prefix}{key}.")
        else:
            out.append(Param(f"{prefix}{key}", value))
    return out


def _entry_lines(entry: Param, base: str) -> List[str]:
    depth = entry.depth if not entry.key else entry.key.count(".")
    indent = base + "  " * depth
    if not entry.key:
        return [f"{indent}# {entry.doc}".rstrip()]
    leaf = entry.key.rsplit(".", 1)[-1]
    if entry.group:
        return [f"{indent}{leaf}:" + (f"  # {entry.doc}" if entry.doc else "")]
    text = f"{leaf}:" if entry.value is None else f"{leaf}: {yaml_scalar(entry.value)}"
    if not entry.in_file:
        text = "# " + text
    line = f"{indent}{text}"
    if not entry.doc:
        return [line]
    trailing = f"{line.ljust(COMMENT_COLUMN - 3)}  # {entry.doc}"
    if len(trailing) <= LINE_WIDTH:
        return [trailing]
    return textwrap.wrap(entry.doc, LINE_WIDTH - len(indent) - 2, initial_indent=f"{indent}# ",
                         subsequent_indent=f"{indent}# ") + [line]


def params_file_text(sections: Mapping[str, Union[Mapping[str, Any], Sequence[Param]]],
                     header: str = "") -> str:
    """A ROS 2 params file with one section per node key: the one params-file writer.

    ``deepc-ros zones`` writes the zones' files with it, and the node-params dataclasses their
    generated, commented files (``deepc-ros params --write config/``,
    :func:`deepc_ros.ros.node_params.render`).

    Parameters
    ----------
    sections : Mapping
        Node key (``/zone_01/plant``, ``/**``) -> its parameters: a mapping (nested or dotted)
        or the entries as they are to be written (:class:`Param`: comments, groups,
        parameters documented but not set).
    header : str
        Comment lines to put first (each starting with ``#`` and ending with a newline).

    Returns
    -------
    str
        The YAML text.
    """
    lines: List[str] = []
    for key, params in sections.items():
        entries = _entries(params) if isinstance(params, Mapping) else list(params)
        lines += [f"{key}:", f"  {ROS_PARAMETERS}:"]
        for entry in entries:
            lines += _entry_lines(entry, "    ")
    return header + "\n".join(lines) + "\n"
