"""Generic machinery behind the config schema: dataclasses in, YAML only as format.

Every section of the configuration is a dataclass whose fields carry type hints and
defaults. :func:`from_dict` builds such a dataclass from plain data (as loaded from
YAML), checking each value against its annotation; unknown keys are rejected with the
dotted path and the closest valid key. A dataclass may define
``validate(self, path: str) -> None`` for range checks; it raises :class:`ConfigError`
naming ``path.field``. Use :func:`check` inside ``validate`` for one-line range checks.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import types
import typing
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

from quad_mj.errors import ConfigError

T = TypeVar("T")

__all__ = ["from_dict", "to_dict", "set_dotted", "check", "closest", "field_paths", "plain_copy", "MAX_GAIN"]


def plain_copy(d: Any, where: str = "config", tuples: bool = False) -> Any:
    """A copy of the dicts and lists (and, with ``tuples``, tuples, as lists) of plain data; other
    values are shared.

    Raises:
      ConfigError: a dict or list that contains itself (names ``where`` and the key path).
    """
    active: set[int] = set()
    seqs = (list, tuple) if tuples else (list,)

    def cp(v: Any, path: str) -> Any:
        if not isinstance(v, (dict, *seqs)):
            return v
        if id(v) in active:
            raise ConfigError(f"{where}: {path or 'the data'}: the value contains itself (a recursive dict or list)")
        active.add(id(v))
        if isinstance(v, dict):
            out: Any = {k: cp(x, f"{path}.{k}" if path else str(k)) for k, x in v.items()}
        else:
            out = [cp(x, f"{path}[{i}]") for i, x in enumerate(v)]
        active.discard(id(v))
        return out

    try:
        return cp(d, "")
    except RecursionError:
        raise ConfigError(f"{where}: nested too deeply") from None


def closest(name: str, options: list[str]) -> str | None:
    """The option closest to ``name`` (difflib ratio >= 0.5), or None."""
    m = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    return m[0] if m else None


def _unknown_key(path: str, key: str, options: list[str]) -> ConfigError:
    where = f"{path}.{key}" if path else key
    hint = closest(key, options)
    msg = f"{where}: unknown key"
    if hint is not None:
        msg += f" (did you mean '{(path + '.') if path else ''}{hint}'?)"
    else:
        msg += f" (valid keys: {', '.join(sorted(options))})"
    return ConfigError(msg)


def _type_name(tp: Any) -> str:
    if tp is type(None):
        return "null"
    if isinstance(tp, type):
        return {"float": "a number", "int": "an integer", "bool": "true/false", "str": "a string"}.get(
            tp.__name__, tp.__name__
        )
    return str(tp).replace("typing.", "")


def _plain(value: Any) -> Any:
    """A numpy scalar or array as the Python number or list it holds (``np.float32(1.0)``,
    ``np.array([0, 0, 0.1])`` from an API user); anything else as it is."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()  # a 0-d array or a scalar gives a Python scalar, an array a (nested) list
    return value


def _convert(value: Any, tp: Any, path: str) -> Any:
    """Check ``value`` against annotation ``tp`` and return the converted value."""
    value = _plain(value)
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, path)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{path}: {value!r} is not {_type_name(tp)}")
    if origin is typing.Literal:
        allowed = get_args(tp)
        if value not in allowed:
            hint = closest(str(value), [str(a) for a in allowed])
            extra = f" (did you mean '{hint}'?)" if hint else ""
            raise ConfigError(f"{path}: {value!r} is not one of {', '.join(map(str, allowed))}{extra}")
        return value
    if origin is list:
        (item_tp,) = get_args(tp) or (Any,)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        return [_convert(v, item_tp, f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        return dict(value)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        return from_dict(tp, value, path)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if not (isinstance(value, float) and value.is_integer()):
                raise ConfigError(f"{path}: expected an integer, got {value!r}")
            value = int(value)
        if abs(value) > 2**53:
            raise ConfigError(f"{path}: {value} is too large (at most 2**53)")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        try:
            x = float(value)
        except OverflowError:
            raise ConfigError(f"{path}: {value} is too large") from None
        if not math.isfinite(x):
            raise ConfigError(f"{path}: must be finite, got {x}")
        return x
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported annotation {tp!r} at {path}")  # a schema bug, not user input


@functools.cache
def _schema(cls: type) -> tuple[dict[str, Any], list[str]]:
    """A config dataclass's resolved annotations and field names, once per class: resolving
    the string annotations (``from __future__ import annotations``) compiles each of them, which
    made ``load_config`` cost ~16 ms and a Monte Carlo of 200 runs several seconds."""
    return get_type_hints(cls), [f.name for f in dataclasses.fields(cls)]


def from_dict(cls: type[T], data: dict[str, Any] | None, path: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, starting from the field defaults.

    Raises:
      ConfigError: unknown key (with the closest valid key), wrong type, or a
        ``validate`` failure; the message starts with the dotted path.
    """
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'config'}: expected a mapping, got {data!r}")
    hints, names = _schema(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if not isinstance(key, str) or key not in names:
            raise _unknown_key(path, str(key), names)
        kwargs[key] = _convert(value, hints[key], f"{path}.{key}" if path else key)
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate(path)
    return obj


def to_dict(obj: Any) -> Any:
    """Plain data (dicts, lists, scalars) from a config dataclass, for YAML output."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def field_paths(cls: type, prefix: str = "") -> list[str]:
    """Every dotted leaf key of a config dataclass (for suggestions and docs)."""
    out: list[str] = []
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        p = f"{prefix}.{f.name}" if prefix else f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out.extend(field_paths(tp, p))
        else:
            out.append(p)
    return out


def set_dotted(data: dict[str, Any], dotted: str, value: Any, origin: str = "--set") -> None:
    """Set ``data['a']['b']['c'] = value`` for ``dotted == 'a.b.c'``, creating levels.

    A segment may index a list of sections: ``wind.gusts[0].amplitude`` sets the first gust's
    amplitude; index ``len(list)`` appends a new entry (built from the defaults), so
    ``wind.gusts[0].amplitude=5`` alone gives one gust. ``origin``: what an error calls the
    override (the CLI's ``--set``; the Python API's ``overrides``).
    """
    keys = dotted.split(".")
    if not all(keys):
        raise ConfigError(f"{origin} {dotted}: empty key segment")
    node: Any = data
    for n, k in enumerate(keys):
        last = n == len(keys) - 1
        m = _INDEXED.match(k)
        if m is None:
            if last:
                node[k] = value
                return
            nxt = node.get(k)
            if nxt is None:
                nxt = node[k] = {}
            if not isinstance(nxt, dict):
                raise ConfigError(f"{origin} {dotted}: '{k}' is a value, not a section")
            node = nxt
            continue
        name, digits = m.group(1), m.group(2)
        lst = node.get(name)
        if lst is None:
            lst = node[name] = []
        if not isinstance(lst, list):
            raise ConfigError(f"{origin} {dotted}: '{name}' is not a list")
        if len(digits) > 18:  # int() refuses more than 4300 digits; any such index is past the end
            short = ".".join(keys[:n] + [f"{name}[<{len(digits)} digits>]"] + keys[n + 1:])
            raise ConfigError(f"{origin} {short}: '{name}' has {len(lst)} entries; index of {len(digits)} digits is "
                              f"past the end (index {len(lst)} adds one)")
        i = int(digits)
        if i > len(lst):
            raise ConfigError(f"{origin} {dotted}: '{name}' has {len(lst)} entries; index {i} is past the end "
                              f"(index {len(lst)} adds one)")
        if last:
            if i == len(lst):
                lst.append(value)
            else:
                lst[i] = value
            return
        if i == len(lst):
            lst.append({})
        if not isinstance(lst[i], dict):
            raise ConfigError(f"{origin} {dotted}: '{name}[{i}]' is a value, not a section")
        node = lst[i]


_INDEXED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


MAX_GAIN = 1e6
"""Largest controller gain accepted (1/s, 1/s^2, ... in the gain's units): a gain past it gives a
step that no control rate resolves, and 1e300 overflows to inf within a tick."""


def check(ok: bool, path: str, message: str) -> None:
    """Raise ConfigError(f"{path}: {message}") unless ``ok``."""
    if not ok:
        raise ConfigError(f"{path}: {message}")
