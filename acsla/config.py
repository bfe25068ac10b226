"""Typed config trees from YAML: dataclasses built from plain mappings, with one-line errors.

Every scenario/config field is a dataclass field with a type hint; `build` walks a mapping against
the dataclass, rejecting unknown keys and wrong types with a message that names the dotted field.
Value rules (positivity, ranges, cross-field checks) live beside each dataclass in `check` methods.
"""
from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, Union

import yaml


class ConfigError(ValueError):
    """A bad config value; `str(err)` is one line naming the field and the rule."""

    def __init__(self, field: str, rule: str):
        self.field = field
        self.rule = rule
        super().__init__(f"{field}: {rule}")

    def __reduce__(self):  # pickled as (field, rule): a worker process's error reaches the driver as itself
        return type(self), (self.field, self.rule)


T = TypeVar("T")


def require_positive(prefix: str, **values: float) -> None:
    """Each named value must be > 0 (the error names `prefix.name`)."""
    for name, value in values.items():
        if not value > 0:
            raise ConfigError(f"{prefix}.{name}", f"must be > 0, got {value}")


def read_yaml(path: Path, what: str = "scenario") -> dict[str, Any]:
    """Read a YAML mapping, turning every failure into a ConfigError naming the file."""
    try:
        text = Path(path).read_text(encoding="utf-8")  # YAML is UTF-8, whatever the locale
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(what, f"cannot read {path}: {err.__class__.__name__}: {err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0] if str(err) else "parse error"
        raise ConfigError(what, f"{path} is not valid YAML ({first})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(what, f"{path} must hold a YAML mapping, not a {type(data).__name__}")
    return data


def _type_name(tp: Any) -> str:
    if isinstance(tp, type):
        return {"int": "an integer", "float": "a number", "str": "a string", "bool": "true/false"}.get(
            tp.__name__, tp.__name__
        )
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin in (list, tuple):
        return f"a list of {_type_name(args[0])}" if args else "a list"
    return str(tp)


def _convert(value: Any, tp: Any, field: str) -> Any:
    """Convert one YAML value to the annotated type, or raise ConfigError."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, field)
            except ConfigError:
                pass
        raise ConfigError(field, f"expected {_type_name(tp)}, got {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(field, f"expected a mapping of {sorted(f.name for f in dataclasses.fields(tp))}, got {value!r}")
        return build(tp, value, field)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(field, f"expected a mapping, got {value!r}")
        return dict(value)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(field, f"expected {_type_name(tp)}, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(field, f"expected a list of {len(args)} values, got {len(value)}")
            return tuple(_convert(v, a, f"{field}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        item = args[0] if args else Any
        out = [_convert(v, item, f"{field}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if tp is Any:
        return value
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(field, f"expected true/false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(field, f"expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string: take it as the number it is
            try:
                return float(value)
            except ValueError:
                pass
        raise ConfigError(field, f"expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(field, f"expected a string, got {value!r}")
    raise TypeError(f"unsupported config type {tp!r} for {field}")


def build(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Build dataclass `cls` from a mapping; missing keys take the dataclass defaults. A key named
    in the class's RETIRED mapping (removed field -> what replaced it) is refused with that advice."""
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    retired: dict[str, str] = getattr(cls, "RETIRED", {})
    kwargs = {}
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if key in retired:
            raise ConfigError(name, f"no longer a setting: {retired[key]}")
        if key not in known:
            raise ConfigError(name, f"unknown key (known keys here: {', '.join(sorted(known))})")
        kwargs[key] = _convert(value, hints[key], name)
    try:
        obj = cls(**kwargs)
    except TypeError as err:  # a required field is missing
        raise ConfigError(prefix or cls.__name__, str(err)) from None
    check = getattr(obj, "check", None)
    if check is not None:
        check(prefix)
    return obj


def to_dict(obj: Any) -> Any:
    """Plain YAML-ready data from a config tree (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    """The dotted paths at which two config trees (plain data) differ; a key one side lacks counts."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for key in sorted({*a, *b}, key=str) for d in differences(a.get(key, _MISSING), b.get(key, _MISSING), f"{path}.{key}" if path else str(key))]
    return [] if a == b else [path or "(the whole config)"]


_MISSING = object()  # a key one side of differences() lacks


def leaf_paths(cls: type, prefix: str = "") -> dict[str, list[str]]:
    """Map every field name in the tree to the dotted paths that end in it (for overrides)."""
    out: dict[str, list[str]] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}" if prefix else f.name
        out.setdefault(f.name, []).append(path)
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            for name, paths in leaf_paths(tp, path).items():
                out.setdefault(name, []).extend(paths)
    return out


def retired_paths(cls: type, prefix: str = "") -> dict[str, tuple[str, str]]:
    """Every RETIRED key in the tree: its name -> (its dotted path, what replaced it)."""
    out = {name: (f"{prefix}.{name}" if prefix else name, advice) for name, advice in getattr(cls, "RETIRED", {}).items()}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out.update(retired_paths(hints[f.name], f"{prefix}.{f.name}" if prefix else f.name))
    return out


def apply_overrides(data: dict[str, Any], cls: type, overrides: dict[str, Any]) -> dict[str, Any]:
    """Set fields in a raw mapping by dotted path ("sonar.d_max"), by "__" path, or by a unique name."""
    names = leaf_paths(cls)
    for key, value in overrides.items():
        path = key.replace("__", ".")
        if "." not in path:
            paths = names.get(path)
            if not paths:
                retired = retired_paths(cls).get(path)
                if retired is not None:  # as build() says it of a dotted path (threads=2, not env.threads=2)
                    raise ConfigError(retired[0], f"no longer a setting: {retired[1]}")
                raise ConfigError(key, f"unknown override (not a field of the {'scenario' if cls.__name__ == 'Scenario' else 'config'})")
            if len(paths) > 1:
                raise ConfigError(key, f"ambiguous override: name one of {', '.join(paths)}")
            path = paths[0]
        node = data
        parts = path.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(path, f"cannot set a field inside {part!r}, which is not a mapping")
            node = child
        node[parts[-1]] = value
    return data


def parse_assignment(text: str) -> tuple[str, Any]:
    """`key=value` from the command line; the value is read as YAML (numbers, lists, null)."""
    if "=" not in text:
        raise ConfigError(text, "an override must look like key=value")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return key.strip(), value
