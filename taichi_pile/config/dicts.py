"""Configurations as plain data: a section to a dict and back (TOML, the CLI's --set, a sweep's
tasks), dotted keys such as "walls[0].material.mu_s", and TOML's numbers and lists turned into
the fields' types (an int where a float is meant becomes a float, a list a tuple of floats)."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import fields
from typing import Any

from .checks import ConfigError, fail


def to_dict(obj: Any) -> dict[str, Any]:
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = [to_dict(x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            out[f.name] = v
    return out


def without_none(data: Any) -> Any:
    """TOML has no null: unset values are left out, also inside lists of tables ([[walls]])."""
    if isinstance(data, dict):
        return {k: without_none(v) for k, v in data.items() if v is not None}
    if isinstance(data, list):
        return [without_none(v) for v in data]
    return data


def merge(target: dict, updates: dict, prefix: str) -> None:
    """Partial updates of a section's dict, each key known there (Config.replace)."""
    for key, value in updates.items():
        if key not in target:
            fail(f"{prefix}.{key}", f"unknown key; allowed: {', '.join(target)}")
        if isinstance(target[key], dict) and isinstance(value, dict):
            merge(target[key], value, f"{prefix}.{key}")
        else:
            target[key] = value


def set_dotted(data: dict, dotted: dict[str, Any]) -> None:
    """Set dotted keys in a configuration's dict, e.g. {"material.mu_s": 0.8}; an item of a
    list is named by its index in brackets and must exist: {"walls[1].material.mu_s": 0.2}."""
    for key, value in dotted.items():
        node, parts = data, key.split(".")
        for depth, part in enumerate(parts):
            path = ".".join(parts[: depth + 1])
            name, index = _indexed(part)
            last = depth == len(parts) - 1
            if not isinstance(node, dict) or name not in node:
                allowed = f"; allowed here: {', '.join(node)}" if isinstance(node, dict) else ""
                fail(path if index is None else path.rsplit("[", 1)[0],
                     ("unknown key" if last and index is None else "unknown section") + allowed)
            if index is None:
                if last:
                    node[name] = value
                elif isinstance(node[name], list):
                    fail(path, f"is a list: name an item by its index, e.g. {path}[0].{parts[depth + 1]}")
                else:
                    node = node[name]
                continue
            items = node[name]
            if not isinstance(items, list):
                fail(path, f"{name} is not a list")
            if index >= len(items):
                fail(path, f"no such item: {name} has {len(items)}")
            if last:
                items[index] = value
            else:
                node = items[index]


def from_dict(cls, data: Any, prefix: str):
    """An instance of the section `cls` from its dict (nested sections and lists of tables
    included), every key known, the values in the fields' types; validated by cls."""
    if dataclasses.is_dataclass(data):
        data = to_dict(data)
    if not isinstance(data, dict):
        fail(prefix.rstrip(".") or "config", f"must be a table of keys, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            fail(f"{prefix}{key}", f"unknown key; allowed: {', '.join(known)}")
    for key, f in known.items():
        if key not in data and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            fail(f"{prefix}{key}", "missing: this key has no default and must be given")
    kwargs = {}
    for key, value in data.items():
        f = known[key]
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        items = f.metadata.get("items")
        if items is not None:
            if not isinstance(value, (list, tuple)):
                fail(f"{prefix}{key}", f"must be a list of tables ([[{key}]] in TOML), got {value!r}")
            kwargs[key] = tuple(from_dict(items, v, f"{prefix}{key}[{k}].") for k, v in enumerate(value))
        elif dataclasses.is_dataclass(default) or (f.metadata.get("section") and value is not None):
            # a section, or an optional one (default None, its class in the field's metadata)
            section = type(default) if dataclasses.is_dataclass(default) else f.metadata["section"]
            kwargs[key] = from_dict(section, value, f"{prefix}{key}.")
        elif "tuple" in str(f.type) and isinstance(value, (list, tuple)):
            kwargs[key] = tuple(_as_float(v) for v in value)
        elif isinstance(default, tuple):
            fail(f"{prefix}{key}", f"must be a list, got {value!r}")
        elif "float" in str(f.type):
            kwargs[key] = _as_float(value)
        else:
            kwargs[key] = value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        if prefix and not str(exc).startswith(prefix):
            raise ConfigError(f"{prefix}{exc}") from None
        raise


def _as_float(value: Any) -> Any:
    """An int as a float (TOML writes 1 for 1.0); anything else as it is, for the checks."""
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


def _indexed(part: str) -> tuple[str, int | None]:
    """'walls[2]' -> ('walls', 2); 'mu_s' -> ('mu_s', None)."""
    match = re.fullmatch(r"(\w+)\[(\d+)\]", part)
    return (match[1], int(match[2])) if match else (part, None)
