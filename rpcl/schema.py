"""One typed schema for every setting a user writes: ``--set key=value`` and suite files.

The types are read from the code that uses the values (the fields of
:class:`rpcl.config.RPCLConfig` and of each baseline's settings dataclass, the annotated
parameters of a demonstrator's constructor), so a new field is checked with no edit here.
Ranges stay with their owners (:func:`rpcl.config.validate`, the settings' ``validate``).

Strict types: no string or float ever becomes an int, a bool is never a number, every
number is finite, a tuple is a list of its element type.

The ``--set`` grammar, one for all of them::

    --set key=VALUE

``VALUE`` is JSON (``3``, ``0.1``, ``true``, ``[32, 32]``, ``"utility"``); where the field
is a string a bare word is the same string (``stop=utility`` = ``stop="utility"``), and where
it is a tuple a bare comma-separated list is the same list (``gammas=0.9,0.995`` =
``gammas=[0.9, 0.995]``); where it is optional, ``null``, ``none``, ``off`` or nothing is
None (``reward_grad_clip=off``). A choice is a ``Literal[...]`` field: one of its values
(``stop=utility``), as its values' type is written. :func:`written` is the inverse.

The help of a dataclass's fields is their attribute docstrings (:func:`attribute_docs`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from robots import RobotError

__all__ = [
    "MAX_DEPTH",
    "SchemaError",
    "attribute_docs",
    "bad_choice",
    "check_value",
    "check_values",
    "choices",
    "dataclass_types",
    "describe",
    "nesting_depth",
    "parse_assignments",
    "parse_text",
    "signature_types",
    "written",
]


class SchemaError(RobotError):
    """A value of the wrong type, or an unknown key. The message says which and why."""


def choices(annotation: Any) -> tuple[Any, ...] | None:
    """The values a ``Literal[...]`` annotation allows, or None for any other type."""
    if typing.get_origin(annotation) is typing.Literal:
        return typing.get_args(annotation)
    return None


def describe(annotation: Any) -> str:
    """A type as a user reads it: ``an integer``, ``a list of numbers``, ``true or false``,
    ``one of ['none', 'utility']``."""
    if (allowed := choices(annotation)) is not None:
        return f"one of {list(allowed)}"
    if annotation is Any:
        return "any value"
    if annotation is bool:
        return "true or false"
    if annotation is int:
        return "an integer"
    if annotation is float:
        return "a finite number"
    if annotation is str:
        return "a string"
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is tuple or origin is list:
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} values"
        inner = describe(args[0]) if args else "any value"
        inner = {"an integer": "integers", "a finite number": "finite numbers"}.get(inner, inner)
        return f"a list of {inner}"
    if origin is dict:
        return "a table"
    if origin in (typing.Union, types.UnionType):
        parts = [describe(a) for a in args if a is not type(None)]
        text = " or ".join(parts)
        return text + (" or null" if type(None) in args else "")
    return getattr(annotation, "__name__", str(annotation))


def check_value(value: Any, annotation: Any) -> Any:
    """``value`` checked against ``annotation`` strictly; lists become tuples for tuples.

    Parameters
    ----------
    value
        A JSON / TOML value (or a Python value of the same kinds).
    annotation
        A type: ``bool``, ``int``, ``float``, ``str``, ``Literal[...]``, ``tuple[T, ...]``,
        ``list[T]``, ``dict[str, T]``, ``X | None``, ``Any``, or a class (then
        ``isinstance``).

    Returns
    -------
    Any
        The value, normalised (``int`` for NumPy integers, ``float`` for numbers of a float
        field, ``tuple`` for a list of a tuple field).

    Raises
    ------
    SchemaError
        The value does not have the type; the message says what was expected.
    """
    want = describe(annotation)
    if annotation is Any:
        return value
    if (allowed := choices(annotation)) is not None:
        if isinstance(value, str | int | float) and not _is_bool(value) and value in allowed:
            return value
        raise SchemaError(f"choose one of {list(allowed)}")
    if annotation is bool:
        if _is_bool(value):
            return bool(value)
        raise SchemaError(f"expected {want}")
    if annotation is int:
        if isinstance(value, int | np.integer) and not _is_bool(value):
            return int(value)
        raise SchemaError(f"expected {want}")
    if annotation is float:
        if isinstance(value, int | float | np.integer | np.floating) and not _is_bool(value):
            try:
                number = float(value)
            except OverflowError:  # an integer beyond any float
                number = math.inf
            _check_finite(number, want, repr(value))
            return number
        raise SchemaError(f"expected {want}")
    if annotation is str:
        if isinstance(value, str):
            return value
        raise SchemaError(f"expected {want}")
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return check_value(value, arg)
            except SchemaError:
                continue
        raise SchemaError(f"expected {want}")
    if origin is tuple or origin is list:
        if not isinstance(value, list | tuple):
            raise SchemaError(f"expected {want}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise SchemaError(f"expected {want}")
            items = [_item(v, a, i, want) for i, (v, a) in enumerate(zip(value, args, strict=True))]
        else:
            arg = args[0] if args else Any
            items = [_item(v, arg, i, want) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise SchemaError(f"expected {want}")
        arg = args[1] if len(args) == 2 else Any
        return {k: check_value(v, arg) for k, v in value.items()}
    if isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        raise SchemaError(f"expected {want}")
    return value  # an annotation this schema does not know: the owner's checks decide


def _is_bool(value: Any) -> bool:
    """A bool (Python's or NumPy's): never a number here, although ``bool`` is an ``int``."""
    return isinstance(value, bool | np.bool_)


def _check_finite(number: float, want: str, written: str) -> None:
    """The one finiteness check: ``inf`` and ``nan`` are never a setting's value."""
    if not math.isfinite(number):
        raise SchemaError(f"expected {want}, not {_short(written)}")


def _item(value: Any, annotation: Any, index: int, want: str) -> Any:
    try:
        return check_value(value, annotation)
    except SchemaError as exc:
        raise SchemaError(f"expected {want} (item {index + 1}: {exc})") from None


def dataclass_types(cls: type, exclude: Iterable[str] = ()) -> dict[str, Any]:
    """``{field name: type}`` of a dataclass (``from __future__`` annotations resolved)."""
    hints = typing.get_type_hints(cls)
    skip = set(exclude)
    return {f.name: hints.get(f.name, Any) for f in dataclasses.fields(cls) if f.name not in skip}


@functools.cache
def _choice_fields(cls: type) -> dict[str, Any]:
    return {k: t for k, t in dataclass_types(cls).items() if choices(t) is not None}


def bad_choice(instance: Any) -> tuple[str, str] | None:
    """The first ``Literal[...]`` field of a dataclass instance holding another value, as
    ``(field name, why)``; None when every choice is one of its values."""
    for name, annotation in _choice_fields(type(instance)).items():
        try:
            check_value(getattr(instance, name), annotation)
        except SchemaError as exc:
            return name, str(exc)
    return None


def signature_types(fn: Callable[..., Any], exclude: Iterable[str] = ()) -> dict[str, Any]:
    """``{parameter name: type}`` of a callable's keyword parameters (``Any`` unannotated)."""
    import inspect

    try:
        hints = typing.get_type_hints(fn)
    except Exception:  # an annotation that does not resolve: leave those to the callee
        hints = {}
    skip = {"self", *exclude}
    out = {}
    for name, p in inspect.signature(fn).parameters.items():
        if name in skip or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY):
            continue
        out[name] = hints.get(name, Any)
    return out


def parse_text(text: str, annotation: Any) -> Any:
    """The value a ``--set`` text stands for, checked against ``annotation``.

    Raises
    ------
    SchemaError
        Not a value of the type (the message says what was expected).
    """
    raw = text.strip()
    kinds = _flat(annotation)
    if type(None) in kinds and raw.lower() in _NONE_WORDS:
        return None
    try:
        value = json.loads(raw)
    except (ValueError, RecursionError):  # not JSON (or a number of over 4300 digits)
        value = _bare(raw, kinds)
    else:
        if str in kinds and not isinstance(value, str):
            value = raw  # a string field: `name=1` is the string "1"
        elif isinstance(value, float):  # also where the type would take any value
            _check_finite(value, describe(annotation), repr(raw))
    return check_value(value, annotation)


_NONE_WORDS = ("", "null", "none", "off")  # an optional setting switched off


def _flat(annotation: Any) -> set[Any]:
    """The alternatives of a union (the annotation itself otherwise), by origin; a choice
    by the types of its values (a choice of strings is written as a string)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        alternatives = typing.get_args(annotation)
    else:
        alternatives = (annotation,)
    out = set()
    for a in alternatives:
        allowed = choices(a)
        out.update(
            {type(v) for v in allowed} if allowed is not None else {typing.get_origin(a) or a}
        )
    return out


def written(value: Any) -> str:
    """``value`` as ``--set`` writes it (:func:`parse_text` reads it back): a bare string,
    ``true``/``false``, ``none``, a number; a list or a table as JSON."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    if isinstance(value, tuple | list | dict):
        return json.dumps(list(value) if isinstance(value, tuple) else value, separators=(",", ":"))
    return str(value)


def attribute_docs(cls: type) -> dict[str, str]:
    """``{field name: docstring}`` of a class's attribute docstrings: the string literal
    written below a field's annotated assignment (as CleanRL's ``Args`` documents its
    fields), read from the source; a field without one is left out, and a class whose
    source is not installed has none."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    out = {}
    for stmt, after in itertools.pairwise(body):
        if (
            isinstance(stmt, ast.AnnAssign)
            and isinstance(stmt.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            out[stmt.target.id] = inspect.cleandoc(after.value.value)
    return out


def _bare(raw: str, kinds: set[Any]) -> Any:
    """A text that is not JSON: a bare string, or a bare comma-separated list."""
    if (tuple in kinds or list in kinds) and "," in raw and not raw.startswith("["):
        try:
            return json.loads(f"[{raw}]")
        except (ValueError, RecursionError):
            pass
    return raw


def check_values(
    values: Mapping[str, Any], types_: Mapping[str, Any], what: str = "setting"
) -> dict[str, Any]:
    """Every key known and every value of its type (:func:`check_value`).

    Parameters
    ----------
    values
        ``{key: value}`` (from TOML, JSON or code).
    types_
        ``{key: type}`` of what may be set.
    what
        What the keys are, for messages (``hyper-parameter``).

    Returns
    -------
    dict
        ``{key: typed value}``.

    Raises
    ------
    SchemaError
        ``unknown {what} 'key'; known: ...`` or ``{what} key=value: why``.
    """
    out = {}
    for key, value in values.items():
        _check_known(key, types_, f"unknown {what} {key!r}")
        try:
            out[key] = check_value(value, types_[key])
        except SchemaError as exc:
            raise SchemaError(f"{what} {key}={_short(repr(value))}: {exc}") from None
    return out


def parse_assignments(
    pairs: Iterable[str] | None,
    types_: Mapping[str, Any],
    what: str = "setting",
    flag: str = "--set",
) -> dict[str, Any]:
    """Parse ``key=value`` strings against ``types_`` (the one ``--set`` grammar).

    Parameters
    ----------
    pairs
        The ``--set`` arguments, in order (a key given twice is an error).
    types_
        ``{key: type}`` of what may be set.
    what
        What the keys are, for messages (``hyper-parameter``, ``lqr parameter``).
    flag
        The option, for messages.

    Returns
    -------
    dict
        ``{key: typed value}``.

    Raises
    ------
    SchemaError
        A malformed item, an unknown or repeated key (with the known ones), a value of the
        wrong type; the message names the key, the value and why.
    """
    out: dict[str, Any] = {}
    for pair in pairs or ():
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SchemaError(f"{flag} expects key=value, got {pair!r}")
        _check_known(key, types_, f"{flag} {_short(_printable(key))}: unknown {what}")
        if key in out:
            raise SchemaError(f"{flag} {key} is given twice")
        try:
            out[key] = parse_text(raw, types_[key])
        except SchemaError as exc:
            raise SchemaError(f"{flag} {key}={_short(_printable(raw.strip()))}: {exc}") from None
    return out


def _check_known(key: str, types_: Mapping[str, Any], unknown: str) -> None:
    """The one unknown-key check: ``unknown`` and the known keys when ``key`` is not one."""
    if key not in types_:
        raise SchemaError(f"{unknown}; known: {', '.join(sorted(types_)) or 'none'}")


def _printable(text: str) -> str:
    """``text`` as written where it prints on one line, else its escaped repr (a newline in
    a key or value would split the one-line message)."""
    return text if text.isprintable() else repr(text)


def _short(text: str, width: int = 60) -> str:
    """``text`` cut to ``width`` characters for a one-line message."""
    return text if len(text) <= width else text[: width - 3] + "..."


# Nesting deeper than this is refused in every nested input (suite files, --against files,
# checkpoints): a setting nests a few levels at most, and recursive readers (the TOML
# parser, the checks here) would otherwise end in a RecursionError.
MAX_DEPTH = 64


def nesting_depth(value: Any, limit: int = MAX_DEPTH) -> int:
    """How deep ``value`` nests lists, tuples and dicts (a scalar: 0), counted without
    recursion and only up to ``limit + 1`` (so a 10 000-deep value costs ``limit`` steps)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Iterable[Any] = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        deepest = max(deepest, depth + 1)
        if deepest > limit:
            return deepest
        stack.extend((c, depth + 1) for c in children if isinstance(c, dict | list | tuple))
    return deepest
