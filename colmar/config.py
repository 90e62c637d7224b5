"""Typed, strictly validated YAML configs.

A config is a tree of frozen dataclasses. Every field carries its documentation
and bounds in `field(metadata=...)` via `option(...)`. Loading rejects unknown
keys (suggesting the close match), wrong types and out-of-range values, always
naming the key path and the file or the override that set it. Overrides use
dotted paths: `ppo.lr=3e-4`. A file may start from another with `base: other.yaml` (relative to
its own folder); its keys are laid over the base's, section by section.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from colmar.errors import ConfigError
from colmar.staging import write_atomically

T = TypeVar("T")
_EXPONENT_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def option(default, help: str, *, low=None, high=None, choices=None):
    """A documented config field with optional inclusive bounds or a set of choices."""
    metadata = {"help": help, "low": low, "high": high, "choices": choices}
    if isinstance(default, (list, dict)) or dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: default, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def section(cls, help: str):
    """A nested config section with its defaults."""
    return dataclasses.field(default_factory=cls, metadata={"help": help})


def _type_name(kind) -> str:
    return getattr(kind, "__name__", str(kind))


def _key_error(where: str, problem: str) -> ConfigError:
    return ConfigError(f"{where}: {problem}", key=where)


def _coerce(value, kind, where: str):
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(kind)
        if value is None and type(None) in options:
            return None
        for candidate in options:
            if candidate is type(None):
                continue
            try:
                return _coerce(value, candidate, where)
            except ConfigError:
                continue
        raise _key_error(where, f"expected {' or '.join(_type_name(o) for o in options)}, got {value!r}")
    if origin in (tuple, list):
        (item_kind, *_rest) = typing.get_args(kind) or (Any,)
        if not isinstance(value, (list, tuple)):
            raise _key_error(where, f"expected a list, got {value!r}")
        items = [_coerce(item, item_kind, f"{where}[{i}]") for i, item in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if kind is Any:
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise _key_error(where, f"expected true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _key_error(where, f"expected an integer, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, str) and _EXPONENT_FLOAT.match(value):
            return float(value)  # YAML 1.1 reads 3e-4 (no dot) as a string
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _key_error(where, f"expected a number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise _key_error(where, f"expected a string, got {value!r}")
        return value
    if dataclasses.is_dataclass(kind):
        return from_dict(kind, value, where)
    raise _key_error(where, f"unsupported config type {kind!r}")


def _check_bounds(value, metadata, where: str) -> None:
    low, high, choices = metadata.get("low"), metadata.get("high"), metadata.get("choices")
    if choices is not None and value not in choices:
        raise _key_error(where, f"{value!r} is not one of {', '.join(map(repr, choices))}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if low is not None and value < low:
            raise _key_error(where, f"{value!r} is below the minimum {low}")
        if high is not None and value > high:
            raise _key_error(where, f"{value!r} is above the maximum {high}")


def from_dict(cls: type[T], data, where: str = "") -> T:
    """Build the dataclass `cls` from a mapping, validating every key on the way."""
    label = where or "config"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise _key_error(label, f"expected a mapping of keys, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for key in data:
        if key not in fields:
            close = difflib.get_close_matches(str(key), fields, n=1)
            hint = f"; did you mean {(where + '.' if where else '') + close[0]!r}?" if close else ""
            raise _key_error((where + '.' if where else '') + str(key), f"unknown key{hint}")
    values = {}
    for name, spec in fields.items():
        path = f"{where}.{name}" if where else name
        if name in data:
            values[name] = _coerce(data[name], hints[name], path)
            _check_bounds(values[name], spec.metadata, path)
    return cls(**values)


def to_dict(config) -> dict:
    def plain(value):
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value
    return {k: plain(v) for k, v in dataclasses.asdict(config).items()}


def _set_path(tree: dict, path: str, value) -> None:
    keys = path.split(".")
    node = tree
    for key in keys[:-1]:
        child = node.setdefault(key, {})
        if not isinstance(child, dict):
            raise ConfigError(f"override {path}: {key!r} is a value, not a section")
        node = child
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    path, sep, raw = text.partition("=")
    if not sep or not path or any(not part for part in path.split(".")):
        raise ConfigError(f"override {text!r}: expected key.path=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as error:
        raise ConfigError(f"override {text!r}: cannot parse the value ({error})") from None
    return path, value


def load_config(cls: type[T], path: str | Path | None = None, overrides: typing.Sequence[str] = ()) -> T:
    """Load `cls` from a YAML file (or defaults) plus dotted overrides; errors name the key and the file or override."""
    tree: dict = {}
    source = "defaults"
    if path is not None:
        source = str(path)
        tree = _read_tree(Path(path), ())
    # Which override last set each key path (and everything below it); other keys came from `source`.
    override_of: dict[str, str] = {}
    for text in overrides:
        key, value = parse_override(text)
        _set_path(tree, key, value)
        override_of = {owned: owner for owned, owner in override_of.items()
                       if not owned.startswith(key + ".")}
        override_of[key] = f"override {text}"
    try:
        return from_dict(cls, tree)
    except ConfigError as error:
        raise ConfigError(f"{_blame(error.key, override_of, source)}: {error}", key=error.key) from None


def _read_tree(path: Path, chain: tuple[Path, ...]) -> dict:
    """The YAML mapping at `path`, laid over the file its `base:` key names (relative to `path`'s folder)."""
    if not path.is_file():
        raise ConfigError(f"{chain[-1]}: base {path}: config file not found" if chain
                          else f"{path}: config file not found")
    try:
        tree = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({error})") from None
    if not isinstance(tree, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    base = tree.pop("base", None)
    if base is None:
        return tree
    if not isinstance(base, str):
        raise ConfigError(f"{path}: base: expected the path of a YAML config, got {base!r}")
    base_path = path.parent / base
    if base_path.resolve() in {link.resolve() for link in (*chain, path)}:
        raise ConfigError(f"{path}: base {base}: configs include each other")
    return _merged(_read_tree(base_path, (*chain, path)), tree)


def _merged(base: dict, over: dict) -> dict:
    """`over` laid on `base`: sections merge key by key, any other value replaces the base's."""
    merged = dict(base)
    for key, value in over.items():
        both_sections = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = _merged(merged[key], value) if both_sections else value
    return merged


def _blame(key: str, override_of: dict[str, str], source: str) -> str:
    """The override that set `key`, a section above it or a key below it (`env.sensor.width=32`
    where `env` is unknown), else the file (or "defaults")."""
    key = re.sub(r"\[\d+\]", "", key)
    parts = key.split(".")
    for depth in range(len(parts), 0, -1):
        owner = override_of.get(".".join(parts[:depth]))
        if owner is not None:
            return owner
    below = [owner for owned, owner in override_of.items() if owned.startswith(key + ".")]
    return below[0] if below else source


def save_config(config, path: str | Path) -> None:
    """Written whole or not at all: a run resumes from this file."""
    write_atomically(path, yaml.safe_dump(to_dict(config), sort_keys=False))


def describe(cls, prefix: str = "", instance=None) -> list[tuple[str, str, str]]:
    """(key path, value, help) for every leaf key of `instance` (default: the defaults): `colmar config`."""
    rows = []
    instance = cls() if instance is None else instance
    for spec in dataclasses.fields(cls):
        path = f"{prefix}{spec.name}"
        value = getattr(instance, spec.name)
        if dataclasses.is_dataclass(value):
            rows.extend(describe(type(value), path + ".", value))
        else:
            rows.append((path, repr(value), spec.metadata.get("help", "") + _bounds_text(spec.metadata)))
    return rows


def _bounds_text(metadata) -> str:
    """What `load_config` accepts for a field, as `colmar config` prints it after the help."""
    low, high, choices = metadata.get("low"), metadata.get("high"), metadata.get("choices")
    if choices:
        return f" [one of: {', '.join(map(str, choices))}]"
    if low is not None and high is not None:
        return f" [{low:g} to {high:g}]"
    if low is not None:
        return f" [>= {low:g}]"
    return f" [<= {high:g}]" if high is not None else ""


def reject_flag_overrides(overrides: typing.Sequence[str], flags: dict[str, str]) -> None:
    """A ConfigError for an override of a key that a command sets from its own flag (which would
    silently win over, or lose to, the override): `flags` maps such keys to their flag."""
    for text in overrides:
        key = parse_override(text)[0]
        if key in flags:
            raise ConfigError(f"override {text!r}: set {key} with {flags[key]}")
