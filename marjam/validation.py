"""Typed configuration from plain data: the one validator of scenario files, training and
algorithm configs, and experiment files.

A configuration is a (frozen or plain) dataclass whose fields carry their defaults, their type
hints and, through `setting`, their bounds.  `parse_config` walks the fields and their hints,
fills missing keys from the defaults, refuses unknown keys, wrong types (no silent coercion:
1.5 is not an integer, "8" is not a number), non-finite numbers and values outside each
field's bounds, then runs the cross-field checks registered for the class (`CROSS_CHECKS`).
An integer too large for its field (beyond a float's range, past a 64-bit integer where the
field has no upper bound of its own, or with more digits than Python will print) is refused
with the field's "must be <=" bound, or as "too large", never an `OverflowError`; data nested
too deeply is refused, never a `RecursionError`.
Every refusal is an `InvalidConfig` (or the caller's subclass of it) of the form
``<source>: <key.path>: <value>: <reason>``, the value shown capped, so that a YAML alias bomb
is never expanded into a message.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import operator
import reprlib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import field, fields, is_dataclass
from functools import cache
from types import NoneType, UnionType
from typing import Any, Literal, NoReturn, Union, get_args, get_origin, get_type_hints

from .errors import InvalidConfig, InvalidInput

__all__ = ["CROSS_CHECKS", "Problems", "identity_dict", "integer", "legacy_values", "parse_config", "plain", "setting",
           "shown"]

Problems = Iterator[tuple[str, Any, str]]
"""What a cross-field check yields: (key relative to the object, value, reason)."""

CROSS_CHECKS: dict[type, Callable[[Any], Problems]] = {}
"""Per dataclass, the check run on each parsed instance (the scenario's boxes, starts, bands)."""


def setting(default: Any, **checks: Any) -> Any:
    """A dataclass field with a default and bounds the validator enforces.

    Checks: ``ge``, ``gt``, ``le``, ``lt`` (numbers, and every number of a list), ``nonempty``
    (strings and lists), ``item_default`` (the defaults an item of a list fills its missing keys
    from), ``yaml=False`` (not a file key).  ``legacy``: the value that a saved config written
    before the field existed meant (the behaviour it had then): `legacy_values` fills it in when
    such a config is read back, and `identity_dict` leaves a field at it out, so that the runs of
    before keep their identities and read as what they were.
    """
    return field(default=default, metadata=checks, compare=checks.get("yaml", True))


def legacy_values(cls: type) -> dict[str, Any]:
    """{field: its ``legacy`` value} of the dataclass `cls`, for the fields added after configs of
    it were first saved: merge a saved config over it before parsing, ``{**legacy_values(cls), **saved}``."""
    return {f.name: f.metadata["legacy"] for f in fields(cls) if "legacy" in f.metadata}


def identity_dict(config: Any) -> dict[str, Any]:
    """`dataclasses.asdict(config)` without the fields at their ``legacy`` value: what a run's
    identity hashes, so that adding a field changes no identity of a run made before it."""
    data = dataclasses.asdict(config)
    for name, old in legacy_values(type(config)).items():
        if data[name] == old:
            del data[name]
    return data


def parse_config(cls: type, data: Any, source: str, default: Any = None, error: type = InvalidConfig,
                 path: str = "") -> Any:
    """`data` (plain data: a parsed YAML or JSON mapping) validated into an instance of the
    dataclass `cls`, missing keys filled from `default` (an instance) or the field defaults;
    a refusal raises `error` (a subclass of `InvalidConfig`) naming the key under `path`."""
    try:
        return _parse(cls, data, default, path, source)
    except RecursionError:
        raise error(f"{source}: {path or '(top level)'}: nested too deeply to be read (lists or mappings "
                    "inside one another thousands of times)") from None
    except InvalidConfig as exc:
        if error is InvalidConfig or isinstance(exc, error):
            raise
        raise error(str(exc)) from None


def integer(value: Any, name: str, minimum: int | None = None) -> int:
    """`value` as an int if it is one (Python or NumPy), else `InvalidInput` naming `name`: a seed
    or a count of 1.5, "3" or True is refused, never truncated."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidInput(f"{name} must be an integer, got {_shown.repr(value)} ({type(value).__name__})")
    if minimum is not None and value < minimum:
        raise InvalidInput(f"{name} must be at least {minimum}, got {shown(value)}")
    if abs(value) > INT64_MAX:
        raise InvalidInput(f"{name} is too large: must be at most {INT64_MAX:,} (a 64-bit integer), "
                           f"got {shown(value)}")
    return int(value)


INT64_MAX = 2 ** 63 - 1
"""The largest integer a field without an upper bound of its own takes (a NumPy int64)."""


class _Shown(reprlib.Repr):
    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() <= 200:
            return super().repr_int(x, level)
        # never str(x): Python refuses to print an integer of over 4,300 digits, and it takes time
        return f"{'-' if x < 0 else ''}<an integer of about {int(x.bit_length() * math.log10(2)) + 1:,} digits>"


_shown = _Shown()
_shown.maxlevel, _shown.maxstring, _shown.maxother = 3, 60, 60
_shown.maxlist = _shown.maxtuple = _shown.maxdict = 6


def shown(value: Any) -> str:
    """`value` as a message shows it: bounded work and length, whatever it holds (a YAML alias bomb)."""
    try:
        text = _shown.repr(value)
    except (ValueError, RecursionError):  # an object whose repr refuses: its type says enough
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(source: str, path: str, value: Any, reason: str) -> NoReturn:
    raise InvalidConfig(f"{source}: {path or '(top level)'}: {shown(value)}: {reason}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


@cache
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_list(value: Any) -> bool:
    return isinstance(value, (list, tuple))


def _is_variadic(tp: Any) -> bool:
    args = get_args(tp)
    return get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis


def _noun(tp: Any, plural: bool = False) -> str:
    """How an error names the type: `a number`, `a list of 3 numbers`, ..."""
    if tp is NoneType:
        return "null"
    if tp in (float, int, str, bool) or is_dataclass(tp):
        one, many = {
            float: ("a number", "numbers"),
            int: ("an integer", "integers"),
            str: ("a string", "strings"),
            bool: ("true or false", "booleans"),
        }.get(tp, ("a mapping", "mappings"))
        return many if plural else one
    origin, args = get_origin(tp), get_args(tp)
    if origin is Literal:
        return " or ".join(repr(a) for a in args) if len(args) <= 2 else "one of " + ", ".join(map(repr, args))
    if origin is tuple:
        inner = _noun(args[0], plural=True)
        what = f"of {inner}" if _is_variadic(tp) else f"of {len(args)} {inner}"
        return f"lists {what}" if plural else f"a list {what}"
    return " or ".join(_noun(a) for a in args)


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a mapping"
    if _is_list(value):
        return "a list"
    if _is_number(value):
        return "a number"
    return type(value).__name__


def _matches_kind(tp: Any, value: Any) -> bool:
    """Whether `value` has the shape of `tp` (used to pick the arm of a union)."""
    if tp is NoneType:
        return value is None
    if tp is str or get_origin(tp) is Literal:
        return isinstance(value, str)
    if tp in (float, int):
        return _is_number(value)
    if tp is bool:
        return isinstance(value, bool)
    if is_dataclass(tp):
        return isinstance(value, Mapping)
    return _is_list(value)


def _too_large(checks: Mapping[str, Any], value: int, limit: float | None = None) -> str:
    """The reason an integer beyond what its field can hold is refused: the field's own bound on
    that side where it has one, else "too large" (or "too small") with `limit`."""
    names = (("le", "<="), ("lt", "<")) if value > 0 else (("ge", ">="), ("gt", ">"))
    for name, sign in names:
        if name in checks:
            return f"must be {sign} {_number(checks[name])}"
    side = "large" if value > 0 else "small"
    if limit is None:
        return f"too {side} for a number (beyond {'-' if value < 0 else ''}1.8e308)"
    return f"too {side}: must be {'<=' if value > 0 else '>='} {'-' if value < 0 else ''}{limit:,}"


def _parse(tp: Any, value: Any, default: Any, path: str, source: str,
           checks: Mapping[str, Any] | None = None) -> Any:
    """Convert plain data `value` at `path` to type `tp`.

    `default` fills the missing keys of a dataclass; for a list of
    dataclasses it is the item default.  `checks` are the field's bounds (`setting`), which name
    the limit an integer too large for its type is refused by.
    """
    checks = checks or {}
    if is_dataclass(tp):
        return _parse_dataclass(tp, value, default, path, source)
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, UnionType):
        for arm in args:
            if _matches_kind(arm, value):
                if get_origin(arm) is Literal and value not in get_args(arm):
                    break  # a string that is none of the allowed words
                return _parse(arm, value, default, path, source, checks)
        got = "" if isinstance(value, str) else f", got {_kind(value)}"
        _fail(source, path, value, f"expected {_noun(tp)}{got}")
    if origin is Literal:
        if isinstance(value, str) and value in args:
            return value
        _fail(source, path, value, f"expected {_noun(tp)}")
    if origin is tuple:
        if not _is_list(value):
            _fail(source, path, value, f"expected {_noun(tp)}, got {_kind(value)}")
        if _is_variadic(tp):
            arms = [args[0]] * len(value)
        elif len(value) != len(args):
            items = f"{len(value)} item" + ("" if len(value) == 1 else "s")
            _fail(source, path, value, f"expected {_noun(tp)}, got {items}")
        else:
            arms = list(args)
        return tuple(_parse(a, v, default, f"{path}[{i}]", source, checks)
                     for i, (a, v) in enumerate(zip(arms, value)))
    if tp is NoneType:
        if value is not None:
            _fail(source, path, value, f"expected null, got {_kind(value)}")
        return None
    if tp not in (bool, str, int, float):
        raise TypeError(f"config field type {tp!r} has no parser")
    if not _matches_kind(tp, value):
        _fail(source, path, value, f"expected {_noun(tp)}, got {_kind(value)}")
    if tp in (bool, str):
        return value
    if isinstance(value, numbers.Integral):
        value = int(value)
        if tp is int:
            if abs(value) > INT64_MAX and _unbounded_side(checks, value):
                _fail(source, path, value, _too_large(checks, value, INT64_MAX))
            return value
        try:
            return float(value)
        except OverflowError:
            _fail(source, path, value, _too_large(checks, value))
    if not math.isfinite(value):
        _fail(source, path, value, "must be a finite number")
    if tp is float:
        return float(value)
    if not float(value).is_integer():
        _fail(source, path, value, "expected an integer, got a non-integral number")
    value = int(value)
    if abs(value) > INT64_MAX and _unbounded_side(checks, value):
        _fail(source, path, value, _too_large(checks, value, INT64_MAX))
    return value


def _unbounded_side(checks: Mapping[str, Any], value: int) -> bool:
    """Whether the field has no bound of its own on `value`'s side (then `_too_large` refuses it;
    else the bounds' check does, naming the bound)."""
    names = ("le", "lt") if value > 0 else ("ge", "gt")
    return not any(name in checks for name in names)


def _parse_dataclass(cls: type, data: Any, default: Any, path: str, source: str) -> Any:
    keys = [f for f in fields(cls) if f.metadata.get("yaml", True)]
    if not isinstance(data, Mapping):
        _fail(source, path, data, f"expected a mapping with keys {', '.join(f.name for f in keys)}; got {_kind(data)}")
    allowed = {f.name for f in keys}
    problems = []  # every key's refusal, so that a file's errors are all reported at once
    for key in data:
        if key not in allowed:
            with _collected(problems):
                _fail(source, _join(path, str(key)), data[key], f"unknown key; allowed keys: {', '.join(sorted(allowed))}")
    values = {}
    for f in keys:
        with _collected(problems):
            values[f.name] = _parse_field(cls, f, data, default, _join(path, f.name), source)
    if problems:
        raise problems[0] if len(problems) == 1 else InvalidConfig("\n".join(map(str, problems)))
    obj = cls(**values)
    for key, value, reason in CROSS_CHECKS.get(cls, lambda _: ())(obj):
        _fail(source, _join(path, key), value, reason)
    return obj


@contextmanager
def _collected(problems: list) -> Iterator[None]:
    """Within the block, an `InvalidConfig` is appended to `problems` instead of raised."""
    try:
        yield
    except InvalidConfig as exc:
        problems.append(exc)


def _parse_field(cls: type, f: dataclasses.Field, data: Mapping, default: Any, key_path: str, source: str) -> Any:
    """The value of field `f` of `cls` from `data` (its default where the key is missing)."""
    current = getattr(default, f.name) if default is not None else f.default
    if f.name not in data:
        if current is dataclasses.MISSING:
            _fail(source, key_path, None, "missing required key")
        return current
    raw = data[f.name]
    inner_default = f.metadata.get("item_default") if _is_variadic(_hints(cls)[f.name]) else current
    if inner_default is dataclasses.MISSING:
        inner_default = None
    parsed = _parse(_hints(cls)[f.name], raw, inner_default, key_path, source, f.metadata)
    _check_bounds(f.metadata, parsed, raw, key_path, source)
    return parsed


def _check_bounds(checks: Mapping[str, Any], value: Any, raw: Any, path: str, source: str) -> None:
    if checks.get("nonempty") and len(value) == 0:
        _fail(source, path, raw, "must not be empty")
    bounds = [(name, holds, sign) for name, holds, sign in
              (("ge", operator.ge, ">="), ("gt", operator.gt, ">"), ("le", operator.le, "<="), ("lt", operator.lt, "<"))
              if name in checks]
    if not bounds:
        return
    for where, number in _numbers(value, path):
        for name, holds, sign in bounds:
            if not holds(number, checks[name]):
                _fail(source, where, number if where != path else raw, f"must be {sign} {_number(checks[name])}")


def _number(bound: float) -> str:
    """A bound as a message writes it: 4,294,967,295 and 100,000,000, not 4.29497e+09 and 1e+08."""
    return f"{bound:,}" if float(bound).is_integer() and abs(bound) < 1e15 else f"{bound:g}"


def _numbers(value: Any, path: str) -> Iterator[tuple[str, float]]:
    """Every number in a parsed value (itself, or the items of its lists), with its key path."""
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            yield from _numbers(item, f"{path}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, value


def plain(value: Any) -> Any:
    """Every file key of a config as plain YAML/JSON data (tuples become lists)."""
    if is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in fields(value) if f.metadata.get("yaml", True)}
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    return value
