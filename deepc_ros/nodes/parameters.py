# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Node-params dataclasses as ROS parameters: declare, read back, check (the rclpy glue).

The params files and the dataclasses themselves are rclpy-free (:mod:`deepc_ros.ros.params`,
:mod:`deepc_ros.ros.node_params`). A node refuses to start on a missing params file, an unknown
key or a wrong type, naming the key, the type expected and the file.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Iterable, List, Mapping, Optional

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from deepc_ros.config import ConfigError
from deepc_ros.errors import unknown_key
from deepc_ros.ros import node_params, params


__all__ = [
    "declare_params", "params_from_node", "check_params_files", "check_override_type",
    "check_overrides", "check_file_types", "is_number",
]


def declare_params(node: Node, cls: type, files: Optional[Iterable[str]] = None
                   ) -> List[node_params.ParamSpec]:
    """Declare one ROS parameter per leaf field of the node-params dataclass ``cls``.

    Parameters
    ----------
    node : Node
        The node.
    cls : type
        Its node-params dataclass (:mod:`deepc_ros.ros.node_params`).
    files : iterable of str, optional
        The node's params files (default: those of its command line).

    Returns
    -------
    list of ParamSpec
        What was declared (:func:`deepc_ros.ros.node_params.parameters`).

    Raises
    ------
    ConfigError
        A value of the wrong type given in a params file or with ``-p``, naming key, type and
        file.

    Notes
    -----
    Names, defaults, types and the description come from the fields. Floats are dynamically
    typed so that ``-p u_max:=500`` (an integer on the command line) is accepted. A field whose
    default is None (``eps_g``) is a double parameter left unset ("the core derives it"); an
    empty list default (``wait_for_nodes``) is a string-array parameter left unset (rclpy
    cannot type an empty list). Every parameter is read-only except the class's
    ``runtime_parameters`` and ``guarded_parameters``.
    """
    files = list(files) if files is not None else None
    specs = node_params.parameters(cls)
    for spec in specs:
        check_override_type(node, spec, files)
        descriptor = ParameterDescriptor(read_only=not spec.writable, description=spec.doc,
                                         dynamic_typing=spec.kind == "float")
        if spec.kind == "optional_float":
            node.declare_parameter(spec.name, Parameter.Type.DOUBLE, descriptor)
        elif spec.kind == "str_list" and not spec.default:
            node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, descriptor)
        elif spec.kind == "str_list":
            node.declare_parameter(spec.name, list(spec.default), descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
    return specs


def params_from_node(node: Node, cls: type, specs: Iterable[node_params.ParamSpec]) -> Any:
    """Build the node-params dataclass ``cls`` once from the declared parameters.

    Parameters
    ----------
    node : Node
        The node, its parameters declared by :func:`declare_params`.
    cls : type
        The node-params dataclass.
    specs : iterable of ParamSpec
        What :func:`declare_params` returned.

    Returns
    -------
    object
        The validated instance.

    Raises
    ------
    ConfigError
        An invalid value, naming it and what was expected.
    """
    flat: Dict[str, Any] = {}
    for spec in specs:
        param = node.get_parameter_or(spec.name, Parameter(spec.name, Parameter.Type.NOT_SET))
        if param.type_ == Parameter.Type.NOT_SET:
            continue  # unset: the dataclass's default applies
        value = param.value
        flat[spec.name] = list(value) if isinstance(value, (list, tuple)) else value
    return node_params.from_flat(cls, flat, f"parameters of node {node.get_fully_qualified_name()}")


# rcl-free params-file helpers, re-exported for the nodes (one implementation:
# deepc_ros.ros.params).
params_files = params.params_files
node_params_files = params.node_params_files
node_key_matches = params.node_key_matches
origin_of = params.origin_of
explain_start_error = params.explain_start_error


def check_params_files(files: Iterable[str]) -> None:
    """Every file exists and is a YAML mapping (before rcl parses it, whose error is obscure).

    Parameters
    ----------
    files : iterable of str
        The ``--params-file`` arguments.

    Raises
    ------
    ConfigError
        Naming the first bad file.
    """
    for f in files:
        params.check_params_file(f)


def _overrides(node: Node) -> Mapping[str, Parameter]:
    # rclpy keeps what --params-file and -p gave the node here; it has no public accessor.
    return getattr(node, "_parameter_overrides", {}) or {}


def check_override_type(node: Node, spec: node_params.ParamSpec,
                        files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError if the value given for parameter ``spec`` does not have its type.

    The error names the key, the type expected and the file (an int is a valid float).

    Parameters
    ----------
    node : Node
        The node (its overrides are what ``--params-file`` and ``-p`` gave it).
    spec : ParamSpec
        The parameter.
    files : iterable of str, optional
        The node's params files (default: those of the command line).

    Raises
    ------
    ConfigError
        Naming the key, its value and type, the type expected and where it was set.
    """
    files = node_params_files() if files is None else list(files)
    # The files themselves: with several files rcl silently keeps an earlier value when a later
    # one has another type, so a wrong type in a file would otherwise go unnoticed.
    fqn = node.get_fully_qualified_name()
    for f in files:
        given = params.params_for_node(f, fqn)
        value = given.get(spec.name)
        if value is not None and not spec.accepts(value):
            raise ConfigError(f"params file {f!r}: key {spec.name!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {spec.expected}")
    given = _overrides(node).get(spec.name)
    if given is None or given.type_ == Parameter.Type.NOT_SET:
        return
    if not spec.accepts(given.value):
        raise ConfigError(f"{origin_of(spec.name, files, fqn)}: key {spec.name!r} has "
                          f"{given.value!r} of type {type(given.value).__name__}; expected "
                          f"{spec.expected}")


def check_overrides(node: Node, files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError if the node was given a parameter it does not declare.

    That is an unknown key in a params file or a ``-p`` typo; the error names the key, the
    closest known one and the file.

    Parameters
    ----------
    node : Node
        The node, every parameter declared.
    files : iterable of str, optional
        Its params files (default: those of the command line).

    Raises
    ------
    ConfigError
        Naming the first unknown key.
    """
    files = node_params_files() if files is None else list(files)
    declared = list(getattr(node, "_parameters", {}))
    unknown = sorted(n for n in _overrides(node) if not node.has_parameter(n))
    if not unknown:
        check_file_types(node, files)
        return
    name = unknown[0]
    where = origin_of(name, files, node.get_fully_qualified_name())
    more = f"and {len(unknown) - 1} more: {', '.join(unknown[1:])}" if len(unknown) > 1 else ""
    raise unknown_key(where, name, declared, f"for node {node.get_name()}", more,
                      list_known=False)


_TYPE_NAMES = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "int",
               Parameter.Type.DOUBLE: "float", Parameter.Type.STRING: "str"}


def check_file_types(node: Node, files: Iterable[str]) -> None:
    """Every value a params file gives a declared parameter has that parameter's type.

    rcl keeps an earlier file's value without a word when a later file has another type.

    Parameters
    ----------
    node : Node
        The node, every parameter declared (ROS's own, ``use_sim_time``, too).
    files : iterable of str
        Its params files.

    Raises
    ------
    ConfigError
        Naming the file, the key, its value and type and the type expected.
    """
    files = list(files)
    fqn = node.get_fully_qualified_name()
    for name, param in list(getattr(node, "_parameters", {}).items()):
        want = param.type_
        if want == Parameter.Type.NOT_SET:
            continue
        for f in files:
            given = params.params_for_node(f, fqn)
            if name not in given or given[name] is None:
                continue
            value = given[name]
            try:
                got = Parameter.Type.from_parameter_value(value)
            except TypeError:
                got = None
            if got == want or (want == Parameter.Type.DOUBLE and got == Parameter.Type.INTEGER):
                continue
            if node.describe_parameter(name).dynamic_typing and got in (
                    Parameter.Type.INTEGER, Parameter.Type.DOUBLE) and want in (
                    Parameter.Type.INTEGER, Parameter.Type.DOUBLE):
                continue
            expected = _TYPE_NAMES.get(want, want.name.lower())
            raise ConfigError(f"params file {f!r}: key {name!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {expected}")


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
