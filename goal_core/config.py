"""Config dataclasses <-> plain dicts and YAML, with strict, readable errors.

Every default lives once, in a dataclass in ``goal_core`` (``WorldConfig``,
``MappingConfig``, ``ImaginationConfig``, ``PlannerConfig``...). YAML files in
``config/`` and ROS parameters mirror those dataclasses field by field; these helpers
are the only translation between them.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, Dict, Mapping, Type, TypeVar

T = TypeVar('T')


class ConfigError(ValueError):
    """A config value or key that does not fit its dataclass (names the dotted field)."""


def to_dict(cfg: Any) -> Dict[str, Any]:
    """Dataclass -> nested dict of plain Python values (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = [list(x) if isinstance(x, tuple) else x for x in v]   # nested tuples too
        out[f.name] = v
    return out


def _coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{where}: expected a mapping, got {type(value).__name__}')
        return from_dict(tp, value, _prefix=where + '.')
    if origin is typing.Union:
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], where)
    if tp in (tuple, list):
        origin = tp
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{where}: expected a list, got {value!r}')
        item = args[0] if args else Any
        if origin is tuple and len(args) > 1 and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f'{where}: expected {len(args)} values, got {len(value)}')
            return tuple(_coerce(v, a, f'{where}[{i}]') for i, (v, a) in enumerate(zip(value, args)))
        return (tuple if origin is tuple else list)(
            _coerce(v, item, f'{where}[{i}]') for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{where}: expected true/false, got {value!r}')
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{where}: expected an integer, got {value!r}')
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{where}: expected a number, got {value!r}')
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f'{where}: expected a string, got {value!r}')
        return value
    return value


def from_dict(cls: Type[T], data: Mapping[str, Any], _prefix: str = '') -> T:
    """Build dataclass ``cls`` from ``data``; unknown keys and wrong types raise ConfigError."""
    if data is None:
        data = {}
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f'{_prefix or cls.__name__ + "."}{unknown[0]}: unknown key; '
                          f'{cls.__name__} has {", ".join(sorted(names))}')
    kwargs = {k: _coerce(v, hints[k], f'{_prefix}{k}') for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'{_prefix or cls.__name__}: {exc}') from exc


def load_yaml(path) -> Dict[str, Any]:
    """Read a YAML mapping, with the file name in any error."""
    import yaml
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such config file') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {exc}') from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: top level must be a mapping')
    return data


def load_config(cls: Type[T], path=None, overrides: Mapping[str, Any] = None) -> T:
    """``cls`` defaults, updated from a YAML file, then from dotted ``overrides``."""
    data: Dict[str, Any] = load_yaml(path) if path else {}
    for key, value in (overrides or {}).items():
        node = data
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return from_dict(cls, data)


def dump_yaml(cfg: Any) -> str:
    import yaml
    return yaml.safe_dump(to_dict(cfg), sort_keys=False)
