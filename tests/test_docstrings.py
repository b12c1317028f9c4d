# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Docstrings of the public core API: present, numpydoc, and their Parameters match the signatures.

Modelled on python-control's docstring test. The core modules are everything in
deepc_ros.control, deepc_ros.sim, deepc_ros.bags and deepc_ros.studies, plus deepc_ros.config,
deepc_ros.metrics and the optional top-level modules listed in OPTIONAL (checked when present).
Each must define ``__all__``; its names are the public API checked here.

Rules (numpydoc; sections are a title line underlined with dashes):

- Every public function, class and public method (defined in the class itself) has a docstring.
  Properties, dunder methods and names starting with ``_`` are exempt.
- The "Parameters" section lists exactly the parameters of the signature: no name that is not a
  parameter, none left out. ``self``/``cls`` are never listed. ``*args``/``**kwargs`` are listed
  as ``*args``/``**kwargs`` (the bare name is accepted too). ``a, b : float`` documents both.
  A function without parameters needs no Parameters section.
- A function annotated to return something other than ``None`` has a "Returns" (or "Yields")
  section.
- A class documents its constructor in its own docstring: a "Parameters" section for the
  ``__init__`` parameters (or in the ``__init__`` docstring). A dataclass (and a NamedTuple)
  documents its fields instead, each either in an "Attributes" section of the class docstring or by
  a comment on the field's line or on the comment line(s) just above it (the style of the settings
  dataclasses in deepc_ros.config); an Attributes entry that is not a field fails. A constructor
  inherited from outside deepc_ros (an exception's, a Protocol's) is not checked.
- Public functions and methods carry type hints: every parameter (except ``self``/``cls``) and the
  return value are annotated.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.util
import inspect
import io
import pkgutil
import re
import textwrap
import tokenize
from types import ModuleType
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple

import pytest

CORE_PACKAGES = ("deepc_ros.control", "deepc_ros.sim", "deepc_ros.bags", "deepc_ros.studies")
CORE_MODULES = ("deepc_ros.config", "deepc_ros.metrics")
OPTIONAL = ("deepc_ros.control.methods", "deepc_ros.ros.params", "deepc_ros.ros.wire",
            "deepc_ros.errors", "deepc_ros.ros.node_params", "deepc_ros.ros.zones",
            "deepc_ros.ros.interfaces")

_HEADER = re.compile(r"^\s*-{3,}\s*$")


def core_module_names() -> List[str]:
    names = list(CORE_MODULES)
    for pkg in CORE_PACKAGES:
        mod = importlib.import_module(pkg)
        names += [info.name for info in pkgutil.iter_modules(mod.__path__, pkg + ".")]
    names += [name for name in OPTIONAL if importlib.util.find_spec(name) is not None]
    return sorted(names)


def parse_sections(doc: str) -> Dict[str, List[str]]:
    """Section title -> its lines (dedented relative to the title), for a numpydoc docstring."""
    lines = inspect.cleandoc(doc).splitlines()
    sections: Dict[str, List[str]] = {}
    current: Optional[str] = None
    indent = 0
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and _HEADER.match(nxt) and len(nxt.strip()) == len(line.strip()):
            current = line.strip()
            indent = len(line) - len(line.lstrip())
            sections[current] = []
            i += 2
            continue
        if current is not None:
            sections[current].append(line[indent:] if len(line) >= indent else line.strip())
        i += 1
    return sections


def documented_names(lines: List[str]) -> List[str]:
    """Names of a Parameters/Attributes section: the unindented entry lines, before ' : type'."""
    names: List[str] = []
    for line in lines:
        if not line.strip() or line[0].isspace():
            continue
        head = line.split(" : ", 1)[0].strip()
        names += [n.strip() for n in head.split(",") if n.strip()]
    return names


def test_parser_reads_numpydoc_sections():
    doc = """Summary.

    Parameters
    ----------
    x, y : float
        Coordinates
        over two lines.
    *args
        More.
    flag

    Returns
    -------
    float
        The sum.
    """
    sections = parse_sections(doc)
    assert list(sections) == ["Parameters", "Returns"]
    assert documented_names(sections["Parameters"]) == ["x", "y", "*args", "flag"]
    assert documented_names(sections["Returns"]) == ["float"]


def _signature_names(func: Callable[..., Any],
                     drop_first: bool) -> List[Tuple[str, inspect.Parameter]]:
    params = list(inspect.signature(func).parameters.values())
    if drop_first and params and params[0].name in ("self", "cls"):
        params = params[1:]
    return [(p.name, p) for p in params]


def _spelled(name: str, param: inspect.Parameter) -> Tuple[str, ...]:
    if param.kind is inspect.Parameter.VAR_POSITIONAL:
        return ("*" + name, name)
    if param.kind is inspect.Parameter.VAR_KEYWORD:
        return ("**" + name, name)
    return (name,)


def check_parameters(where: str, doc_names: List[str], params: List[Tuple[str, inspect.Parameter]],
                     section: str) -> List[str]:
    errors = []
    spelled = {s: name for name, p in params for s in _spelled(name, p)}
    for name in doc_names:
        if name not in spelled:
            errors.append(f"{where}: {section} documents {name!r}, which is not a parameter "
                          f"(signature: {', '.join(n for n, _ in params) or 'none'})")
    covered = {spelled[n] for n in doc_names if n in spelled}
    for name, _ in params:
        if name not in covered:
            errors.append(f"{where}: {section} section omits parameter {name!r}")
    return errors


def _returns_something(func: Callable[..., Any]) -> bool:
    ann = inspect.signature(func).return_annotation
    return ann is not inspect.Signature.empty and ann not in (None, "None", type(None))


def check_function(where: str, func: Callable[..., Any], is_method: bool) -> List[str]:
    doc = inspect.getdoc(func)
    if not doc:
        return [f"{where}: no docstring"]
    sections = parse_sections(doc)
    params = _signature_names(func, drop_first=is_method)
    errors = check_parameters(where, documented_names(sections.get("Parameters", [])), params,
                              "Parameters")
    if _returns_something(func) and not ({"Returns", "Yields"} & set(sections)):
        errors.append(f"{where}: returns {inspect.signature(func).return_annotation} but has no "
                      "Returns section")
    for name, p in params:
        if p.annotation is inspect.Parameter.empty:
            errors.append(f"{where}: parameter {name!r} has no type hint")
    if inspect.signature(func).return_annotation is inspect.Signature.empty:
        errors.append(f"{where}: no return type hint")
    return errors


def commented_fields(cls: type) -> List[str]:
    """Fields of a class body documented by a comment or by an attribute docstring.

    A comment on their line or on the line(s) just above, or an attribute docstring: a string
    statement right after the field (PEP 257's "attribute docstrings", the style of do-mpc's
    settings dataclasses; deepc_ros.ros.node_params writes them into the generated config/*.yaml).
    """
    try:
        source, start = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        return []
    text = "".join(source)
    comment_lines: Dict[int, bool] = {}  # line -> the comment stands alone on its line
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            comment_lines[tok.start[0]] = not tok.line[:tok.start[1]].strip()
    tree = ast.parse(textwrap.dedent(text))
    names = []
    body = tree.body[0].body
    for i, node in enumerate(body):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            trailing = any(comment_lines.get(n) is False
                           for n in range(node.lineno, node.end_lineno + 1))
            nxt = body[i + 1] if i + 1 < len(body) else None
            docstring = (isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                         and isinstance(nxt.value.value, str) and nxt.value.value.strip() != "")
            if trailing or comment_lines.get(node.lineno - 1) or docstring:
                names.append(node.target.id)
    return names


def _is_namedtuple(cls: type) -> bool:
    return issubclass(cls, tuple) and hasattr(cls, "_fields")


def check_class(where: str, cls: type) -> List[str]:
    doc = inspect.getdoc(cls) if cls.__doc__ else None
    if not doc or (dataclasses.is_dataclass(cls) and doc.startswith(cls.__name__ + "(")):
        return [f"{where}: no docstring"]  # a dataclass without one gets the generated signature
    sections = parse_sections(doc)
    errors: List[str] = []
    if dataclasses.is_dataclass(cls) or _is_namedtuple(cls):
        if dataclasses.is_dataclass(cls):
            fields = [f.name for f in dataclasses.fields(cls) if f.init]
            all_fields = {f.name for f in dataclasses.fields(cls)}
        else:
            fields = list(cls._fields)
            all_fields = set(fields)
        # A commented class variable (ClassVar) is not a field and needs no entry.
        documented = documented_names(sections.get("Attributes", [])) + [
            n for n in commented_fields(cls) if n in all_fields]
        errors += [f"{where}: Attributes documents {n!r}, which is not a field" for n in documented
                   if n not in all_fields]
        errors += [f"{where}: Attributes section omits field {n!r}" for n in fields
                   if n not in documented]
        if "Parameters" in sections:
            errors.append(f"{where}: a dataclass documents its fields under Attributes, "
                          "not Parameters")
    else:
        init = cls.__dict__.get("__init__") or next(
            (c.__dict__["__init__"] for c in cls.__mro__[1:] if "__init__" in c.__dict__), None)
        # A constructor inherited from outside the package (Exception, typing.Protocol) is not ours.
        if inspect.isfunction(init) and init.__module__.startswith("deepc_ros"):
            params = _signature_names(init, drop_first=True)
            names = documented_names(sections.get("Parameters", []))
            init_doc = inspect.getdoc(init) if init.__doc__ else None
            if not names and init_doc and cls.__dict__.get("__init__") is init:
                names = documented_names(parse_sections(init_doc).get("Parameters", []))
            errors += check_parameters(where, names, params, "Parameters")
    for name, member in vars(cls).items():
        if name.startswith("_") or isinstance(member, property):
            continue
        if isinstance(member, (staticmethod, classmethod)):
            func = member.__func__
            errors += check_function(f"{where}.{name}", func,
                                     is_method=isinstance(member, classmethod))
        elif inspect.isfunction(member):
            errors += check_function(f"{where}.{name}", member, is_method=True)
    return errors


def public_objects(module: ModuleType) -> Iterator[Tuple[str, Any]]:
    for name in module.__all__:
        yield name, getattr(module, name)


def module_errors(name: str) -> List[str]:
    module = importlib.import_module(name)
    if not inspect.getdoc(module):
        return [f"{name}: no module docstring"]
    if not hasattr(module, "__all__"):
        return [f"{name}: no __all__ (the public API must be explicit)"]
    errors: List[str] = []
    for attr in module.__all__:
        if not hasattr(module, attr):
            errors.append(f"{name}.__all__ names {attr!r}, which the module does not define")
    for attr, obj in public_objects(module):
        where = f"{name}.{attr}"
        if getattr(obj, "__module__", name) != name:
            continue  # a re-export: checked in the module that defines it
        if inspect.isclass(obj):
            errors += check_class(where, obj)
        elif inspect.isfunction(obj):
            errors += check_function(where, obj, is_method=False)
    return errors


@pytest.mark.parametrize("name", core_module_names())
def test_public_api_docstrings(name):
    errors = module_errors(name)
    assert not errors, f"{len(errors)} docstring problem(s):\n" + "\n".join(errors)


def test_checker_finds_a_wrong_parameter_list():
    # The checker itself: a docstring that names a non-parameter and omits one is reported twice.
    def f(a: int, b: int) -> int:  # noqa: D417 (the checker's input: a wrong Parameters section)
        """Sum.

        Parameters
        ----------
        a : int
            First.
        c : int
            Not a parameter.

        Returns
        -------
        int
            The sum.
        """
        return a + b

    errors = check_function("f", f, is_method=False)
    assert len(errors) == 2 and "'c'" in errors[0] and "'b'" in errors[1]

    @dataclasses.dataclass
    class D:
        """A record.

        Attributes
        ----------
        x : int
            Documented.
        """

        x: int
        y: int

    assert check_class("D", D) == ["D: Attributes section omits field 'y'"]


def test_checker_accepts_commented_fields():
    @dataclasses.dataclass
    class C:
        """Settings."""

        a: int = 1  # the first
        # the second, documented above
        b: int = 2
        c: int = 3

    assert check_class("C", C) == ["C: Attributes section omits field 'c'"]


def test_checker_accepts_attribute_docstrings_and_not_an_empty_string():
    @dataclasses.dataclass
    class C:
        """Settings."""

        a: int = 1
        """the first"""
        b: int = 2
        ""
        c: int = 3

    assert check_class("C", C) == ["C: Attributes section omits field 'b'",
                                   "C: Attributes section omits field 'c'"]
