"""ROS parameters <-> ``goal_core`` config dataclasses.

Each node owns one config dataclass (``goal_ros.config``), possibly nesting core configs
(``MappingConfig``, ``PlannerConfig``...). Every field becomes a declared parameter with a
typed default, a description (taken from the dataclass docstring's ``Attributes:``) and,
where given, a range; nested dataclasses become dotted names (``mapping.voxel_size_m``),
tuples become arrays. Only fields listed as *runtime* may change after start-up: a change is
validated by rebuilding the dataclass (its ``__post_init__`` checks apply) in the on-set
callback and applied in the post-set callback.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Tuple, Type

from goal_core.config import ConfigError, from_dict, to_dict

Range = Tuple[float, float]


def flatten(cfg: Any, prefix: str = '') -> Dict[str, Any]:
    """Dataclass -> {dotted name: plain value} (lists for tuples)."""
    out = {}
    for key, value in to_dict(cfg).items():
        if isinstance(value, dict):
            out.update(flatten(getattr(cfg, key), f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def unflatten(values: Mapping[str, Any]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for name, value in values.items():
        node = out
        parts = name.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def field_descriptions(cls: Type) -> Dict[str, str]:
    """{dotted field: description} parsed from the ``Attributes:`` sections of docstrings."""
    out: Dict[str, str] = {}
    doc = inspect.getdoc(cls) or ''
    if 'Attributes:' in doc:
        body = doc.split('Attributes:', 1)[1]
        current = []
        for line in body.splitlines():
            m = re.match(r'^\s{0,4}([\w ,/]+):\s*(.*)$', line)
            if m and all(re.fullmatch(r'\w+', n.strip()) for n in re.split('[,/]', m.group(1))):
                current = [n.strip() for n in re.split('[,/]', m.group(1))]
                for n in current:
                    out[n] = m.group(2).strip()
            elif line.strip() and current:
                for n in current:
                    out[n] = (out[n] + ' ' + line.strip()).strip()
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            for k, v in field_descriptions(hints[f.name]).items():
                out[f'{f.name}.{k}'] = v
    return out


def _ros_value(value: Any):
    if isinstance(value, list):
        if not value:
            return []
        if all(isinstance(v, bool) for v in value):
            return [bool(v) for v in value]
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            return [int(v) for v in value]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
        return [str(v) for v in value]
    return value


def _descriptor(name: str, value: Any, description: str, rng: Optional[Range],
                read_only: bool):
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange,
                                    ParameterDescriptor)
    d = ParameterDescriptor(name=name, description=description or name, read_only=read_only)
    if value == [] or (isinstance(value, list) and isinstance(value[0], str)):
        from rcl_interfaces.msg import ParameterType
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    if rng is not None and isinstance(value, bool):
        rng = None
    if rng is not None and isinstance(value, int):
        d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=0)]
    elif rng is not None and isinstance(value, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                     to_value=float(rng[1]), step=0.0)]
    return d


class ConfigParameters:
    """Declares a node's config as parameters and keeps ``.config`` in sync with them.

    Args:
        node: the rclpy node.
        cfg: defaults (a dataclass instance).
        ranges: {dotted name: (min, max)} enforced by rclpy.
        runtime: dotted names that may change after start-up (others are read-only).
        on_change: called with the new config after a successful runtime change.
        check: called with a candidate config at start-up and before a runtime change
            applies; a ``ValueError``/``KeyError`` refuses it (``SetParametersResult`` with
            the reason; the node keeps its old values).
    """

    def __init__(self, node, cfg: Any, ranges: Mapping[str, Range] = None,
                 runtime: Iterable[str] = (), on_change: Callable[[Any], None] = None,
                 check: Callable[[Any], None] = None):
        self._node = node
        self._check = check
        self._cls = type(cfg)
        self._runtime = set(runtime)
        self._on_change = on_change
        # None (Optional fields) has no ROS parameter type: those keep their default.
        self.defaults = {k: v for k, v in flatten(cfg).items() if v is not None}
        unknown = (set(ranges or {}) | self._runtime) - set(self.defaults)
        if unknown:
            raise ConfigError(f'{self._cls.__name__}: no fields {sorted(unknown)}')
        desc = field_descriptions(self._cls)
        for name, value in self.defaults.items():
            value = _ros_value(value)
            d = _descriptor(name, value, desc.get(name, ''), (ranges or {}).get(name),
                            name not in self._runtime)
            if value == []:  # rclpy would infer BYTE_ARRAY from []
                from rclpy.parameter import Parameter
                value = Parameter.Type.STRING_ARRAY
            node.declare_parameter(name, value, d)
        self.config = self.read()
        if check is not None:
            try:
                check(self.config)
            except (ValueError, KeyError) as exc:
                raise ConfigError(f'{self._cls.__name__}: {exc}') from None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _values(self, override: Mapping[str, Any] = None) -> Dict[str, Any]:
        from rclpy.exceptions import ParameterUninitializedException
        vals = {}
        for name in self.defaults:
            try:
                vals[name] = self._node.get_parameter(name).value
            except ParameterUninitializedException:
                vals[name] = self.defaults[name]
        vals.update(override or {})
        return {k: (list(v) if isinstance(v, (tuple, list)) or hasattr(v, 'tolist') else v)
                for k, v in vals.items()}

    def read(self, override: Mapping[str, Any] = None) -> Any:
        """The dataclass built from the current parameter values (``ConfigError`` if bad)."""
        return from_dict(self._cls, unflatten(self._values(override)))

    def _validate(self, params):
        from rcl_interfaces.msg import SetParametersResult
        changes = {p.name: p.value for p in params if p.name in self.defaults}
        try:
            cfg = self.read(changes)
            if self._check is not None and changes:
                self._check(cfg)
        except (ConfigError, ValueError, KeyError) as exc:
            self._node.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, params):
        if not any(p.name in self.defaults for p in params):
            return
        self.config = self.read()
        self._node.get_logger().info(
            'parameters changed: ' + ', '.join(f'{p.name}={p.value!r}' for p in params))
        if self._on_change is not None:
            self._on_change(self.config)


def yaml_parameters(cfg: Any) -> Dict[str, Any]:
    """Nested parameter mapping of a config for a params file (None fields left out)."""
    return unflatten({k: v for k, v in flatten(cfg).items() if v is not None})
