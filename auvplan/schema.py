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
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from auvplan import files
from auvplan.errors import ConfigError, brief

T = TypeVar("T")

# Values a YAML document may hold once its aliases are expanded: far above any real config (a
# paper scenario has a few hundred), far below what an alias bomb ("billion laughs") makes.
MAX_YAML_VALUES = 100_000


class _AliasBomb(Exception):
    pass


class _DuplicateKey(Exception):
    pass


# The one bound on every number auvplan reads (a YAML value, a command-line option, a Python API argument): finite and
# at most MAGNITUDE in size, far beyond any mission or training setting, far below where sums and products overflow; a
# seed in 0 … SEED_MAX (what numpy's and torch's generators take). A value with a narrower meaningful range is checked
# by its config's problems() through the same function.
MAGNITUDE = 1e9
SEED_MAX = 2**32 - 1
SEED_KEYS = ("seed", "seeds", "run_seed")


def number_problems(value: Any, key: str, low: float = -MAGNITUDE, high: float = MAGNITUDE) -> list[str]:
    """``[]`` when ``value`` is a finite number in ``[low, high]``, else one message starting with ``key``
    (see :func:`validated`); a seed key (:data:`SEED_KEYS`, last dotted part or flag) is also bounded to ``0 … SEED_MAX``."""
    last = re.sub(r"\[\d+\]$", "", key.replace("-", "_").split(".")[-1].split()[-1].lstrip("_"))  # "--seed", "plan: seed", "seeds[0]"
    if last in SEED_KEYS:
        low, high = (0, SEED_MAX) if (low, high) == (-MAGNITUDE, MAGNITUDE) else (max(low, 0), min(high, SEED_MAX))
    try:
        ok = math.isfinite(value) and low <= value <= high
    except (OverflowError, TypeError):  # an int too large for a float; not a number
        ok = False
    if ok:
        return []
    bounds = f" from {low:g} to {high:g}" if math.isfinite(low) or math.isfinite(high) else ""
    return [f"{key}: must be a finite number{bounds}, got {brief(value)}"]


def check_number(value: Any, key: str, low: float = -MAGNITUDE, high: float = MAGNITUDE) -> Any:
    """``value``, or the :class:`ConfigError` of :func:`number_problems`."""
    for problem in number_problems(value, key, low, high):
        raise ConfigError(problem)
    return value


class _BadNumber(Exception):
    pass


_DECIMAL_INT = re.compile(r"[-+]?(0|[1-9][0-9_]*)")
MAX_DIGITS = 30  # an integer longer than this is beyond MAGNITUDE whatever it is; int() of 4,300 digits fails


class _BoundedLoader(yaml.SafeLoader):  # (its number constructors are registered below the class)
    """``yaml.SafeLoader`` that refuses a document whose aliases expand beyond :data:`MAX_YAML_VALUES` values,
    and a mapping that gives one key twice (YAML would keep the last one silently)."""

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _expanded_size(node, {})
        return node

    def construct_yaml_int(self, node):
        """Integers in decimal only: YAML 1.1's hex, octal, binary and sexagesimal (``1:30`` is 90) are refused."""
        text = str(self.construct_scalar(node))
        digits = text.replace("_", "").lstrip("+-")
        if not _DECIMAL_INT.fullmatch(text):
            raise _BadNumber(f"line {node.start_mark.line + 1}: {brief(text)} is not a decimal number (YAML 1.1's hex, octal, binary "
                             "and sexagesimal forms are refused; write it in decimal, or quote it for a text)")
        if len(digits) > MAX_DIGITS:
            raise _BadNumber(f"line {node.start_mark.line + 1}: an integer of {len(digits):,} digits; at most {MAGNITUDE:g} is accepted")
        return int(text.replace("_", ""))

    def construct_yaml_float(self, node):
        """Floats without YAML 1.1's sexagesimal form (``1:30.5``)."""
        if ":" in str(self.construct_scalar(node)):
            raise _BadNumber(f"line {node.start_mark.line + 1}: {brief(node.value)} is a sexagesimal number; write it in decimal, "
                             "or quote it for a text")
        return super().construct_yaml_float(node)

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


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)
_BoundedLoader.add_constructor("tag:yaml.org,2002:float", _BoundedLoader.construct_yaml_float)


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
    if (kind := files.special_kind(path)) is not None:
        raise ConfigError(f"{path}: is {kind}, not a regular file; give a YAML file")
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        data = yaml.load(path.read_text(), Loader=_BoundedLoader)  # a SafeLoader
    except (_DuplicateKey, _BadNumber) as err:
        raise ConfigError(f"{path}: {err}") from None
    except OSError as err:  # no permission, an I/O error
        raise ConfigError(f"{path}: cannot be read ({files.reason(err)})") from None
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
    built = validated(cls(**values), source, prefix=f"{key}." if key else "")
    if not key:  # the whole config: every number within the one bound, after each key's own (narrower) check
        for dotted, value in _numbers(built):
            for problem in number_problems(value, dotted):
                raise ConfigError(f"{source}: {problem}")
    return built


def _numbers(value: Any, key: str = ""):
    """(dotted key, number) of every int or float in a built config: its fields, nested configs and lists."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            if not f.metadata.get("internal"):
                yield from _numbers(getattr(value, f.name), f"{key}.{f.name}" if key else f.name)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _numbers(item, f"{key}[{i}]")
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield key, value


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
            for problem in number_problems(value, key, -math.inf, math.inf):  # not finite, or an int beyond a float (the bound: from_dict)
                raise ConfigError(f"{source}: {problem}")
            return float(value)
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            for problem in number_problems(value, key, -(2**63), 2**63 - 1):  # what numpy's and the checks' arithmetic takes (the bound: from_dict)
                raise ConfigError(f"{source}: {problem}")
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
