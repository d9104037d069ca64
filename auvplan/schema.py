"""Dataclass configurations loaded from YAML with strict checking.

:func:`from_dict` builds a (nested) dataclass from plain data and rejects, with one message
naming the file and the dotted key, any unknown key, missing required key or value of the
wrong type. Supported field types: ``bool``, ``int``, ``float``, ``str``, ``X | None``,
``tuple[...]``/``list[X]`` and nested dataclasses (also in lists). Fields whose metadata
marks them ``internal`` are set by code, never read from a file.

One validation convention for every config dataclass: it defines ``problems(self) -> list[str]``,
each message starting with the (dotted) config key it is about, e.g. ``"speed_kmh: must be
positive, got -1"``. :func:`from_dict` calls it on every dataclass it builds, nested ones
included, and :func:`validated` on objects built in code (from command-line options); the CLI
passes a table that names each key's flag, so the library never names flags itself.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from auvplan.errors import ConfigError, brief

T = TypeVar("T")

# Values a YAML document may hold once its aliases are expanded: far above any real config (a
# paper scenario has a few hundred), far below what an alias bomb ("billion laughs") makes.
MAX_YAML_VALUES = 100_000


class _AliasBomb(Exception):
    pass


class _DuplicateKey(Exception):
    pass


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a document whose aliases expand beyond :data:`MAX_YAML_VALUES` values,
    and a mapping that gives one key twice (YAML would keep the last one silently)."""

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _expanded_size(node, {})
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *base` merges; its keys may be overridden
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                if _hashable(key) and key in seen:
                    raise _DuplicateKey(f"key {brief(key)} appears twice (lines {seen[key]} and {line}); give it once")
                if _hashable(key):
                    seen[key] = line
        return super().construct_mapping(node, deep)


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


def _expanded_size(node: yaml.Node, sizes: dict[int, int]) -> int:
    """Values under ``node`` with every alias expanded, counted once per node (memo ``sizes``), stopping at the cap."""
    if id(node) in sizes:
        return sizes[id(node)]
    size = 1
    if isinstance(node, yaml.SequenceNode):
        children = node.value
    elif isinstance(node, yaml.MappingNode):
        children = [item for pair in node.value for item in pair]
    else:
        children = []
    for child in children:
        size += _expanded_size(child, sizes)
        if size > MAX_YAML_VALUES:
            raise _AliasBomb
    sizes[id(node)] = size
    return size


def load_yaml(path: str | Path) -> dict:
    """The mapping at the top of a YAML file, or a :class:`ConfigError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        data = yaml.load(path.read_text(), Loader=_BoundedLoader)  # a SafeLoader
    except _DuplicateKey as err:
        raise ConfigError(f"{path}: {err}") from None
    except _AliasBomb:
        raise ConfigError(f"{path}: its aliases expand to more than {MAX_YAML_VALUES:,} values; refusing it (a YAML alias bomb?)") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a configuration") from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not a text (YAML) file") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from err
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level")
    return data


def from_dict(cls: type[T], data: Any, source: str, key: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; errors name ``source`` and the dotted ``key``."""
    where = f"{source}: {key}" if key else source
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        dotted = f"{key}.{unknown[0]}" if key else unknown[0]
        raise ConfigError(f"{source}: {dotted}: unknown key (known: {', '.join(fields)})")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, field in fields.items():
        dotted = f"{key}.{name}" if key else name
        if name in data:
            values[name] = _convert(hints[name], data[name], source, dotted)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{source}: {dotted}: required key is missing")
    return validated(cls(**values), source, prefix=f"{key}." if key else "")


def validated(obj: T, source: str, flags: Mapping[str, str] | None = None, prefix: str = "") -> T:
    """``obj``, or a :class:`ConfigError` for the first of its ``problems()``.

    Parameters
    ----------
    obj
        A dataclass; one without a ``problems`` method is returned as it is.
    source
        What the values came from (a file name, ``"command line"``), first in the message.
    flags
        Config key → command-line flag (``{"hours": "--hours"}``): a problem about a key given
        as a flag names the flag instead.
    prefix
        Dotted key of ``obj`` inside a larger config (``"fleet."``), put before each key.
    """
    check = getattr(obj, "problems", None)
    problems = check() if check is not None else []
    if problems:
        key, _, message = problems[0].partition(": ")
        name = (flags or {}).get(key, prefix + key)
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ConfigError(f"{source}: {name}: {message}{more}")
    return obj


def _convert(hint: Any, value: Any, source: str, key: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(inner, value, source, key)
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, source, key)
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{source}: {key}: expected a list, got {brief(value)}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{source}: {key}: expected {len(args)} values, got {len(value)}")
            return tuple(_convert(a, v, source, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        item = args[0] if args else Any
        converted = [_convert(item, v, source, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(converted) if origin is tuple else converted
    return _scalar(hint, value, source, key)


def _scalar(hint: Any, value: Any, source: str, key: str) -> Any:
    if hint is Any:
        return value
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{source}: {key}: expected a finite number, got {value}")
            return float(value)
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is str:
        if isinstance(value, str):
            return value
    else:
        raise TypeError(f"unsupported config type {hint!r}")
    raise ConfigError(f"{source}: {key}: expected {hint.__name__}, got {brief(value)}")


def plain(value: Any) -> Any:
    """Tuples → lists, recursively: the plain types written to YAML and checkpoints."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value
