# Copyright 2026 The auv_nn_control Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Table-driven ROS parameters: one declaration table per node, one validator for every change.

Each node lists its parameters as `ParamSpec` entries.  `declare_all` declares them with a
`ParameterDescriptor` (description, range, read_only), validates the start-up values (from a
params file or overrides) and installs an on-set callback that runs every change through
`check`; a bad value is refused with a reason that names the parameter and the rule, and the
node keeps its old value.  Numeric parameters accept integers where a double is expected
(``ros2 param set /controller k_pd "[200, 0, 0, 0, 300, 300]"``), so they are declared with
dynamic typing and typed here.
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

__all__ = ['ParamSpec', 'ParameterError', 'check', 'declare_all', 'spec_table']

_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


class ParameterError(ValueError):
    """A parameter value breaks its rule; the message names the parameter and the rule."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: name, default, type and rule.

    Attributes
    ----------
    name : str
    default : Any
    description : str
    kind : str
        ``double``, ``int``, ``bool``, ``string``, ``double_array`` or ``string_array``.
    length : int, optional
        Fixed length of an array.
    low, high : float, optional
        Inclusive bounds of a number or of every array entry.
    low_open : bool
        The lower bound is exclusive (``> low``).
    choices : tuple, optional
        Allowed values of a string (or of every array entry).
    read_only : bool
        Set at start-up only.
    unit : str
        Shown in the description.

    """

    name: str
    default: Any
    description: str
    kind: str = 'double'
    length: Optional[int] = None
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    choices: Optional[tuple] = None
    read_only: bool = False
    unit: str = ''

    def rule(self) -> str:
        """Return the rule in words, for descriptors and error messages."""
        parts = []
        if self.length is not None:
            parts.append(f'exactly {self.length} entries')
        if self.low is not None:
            parts.append(f'{">" if self.low_open else ">="} {self.low:g}')
        if self.high is not None:
            parts.append(f'<= {self.high:g}')
        if self.choices is not None:
            parts.append('one of ' + ', '.join(str(c) for c in self.choices))
        return '; '.join(parts)

    def descriptor(self) -> ParameterDescriptor:
        """Return the ParameterDescriptor of this parameter."""
        d = ParameterDescriptor(
            name=self.name, type=_TYPES[self.kind], read_only=self.read_only,
            description=self.description + (f' [{self.unit}]' if self.unit else ''),
            additional_constraints=self.rule())
        numeric = self.kind in ('double', 'double_array')
        d.dynamic_typing = numeric
        if self.kind == 'double' and self.low is not None and self.high is not None:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]
        if self.kind == 'int' and self.low is not None and self.high is not None:
            d.integer_range = [IntegerRange(
                from_value=int(self.low), to_value=int(self.high), step=1)]
        return d


def _number(spec: ParamSpec, v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(f'{where}: must be a number, got {v!r}')
    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(f'{where}: must be finite, got {v}')
    if spec.low is not None and (v <= spec.low if spec.low_open else v < spec.low):
        raise ParameterError(f'{where}: must be {">" if spec.low_open else ">="} '
                             f'{spec.low:g}, got {v:g}')
    if spec.high is not None and v > spec.high:
        raise ParameterError(f'{where}: must be <= {spec.high:g}, got {v:g}')
    return v


def check(spec: ParamSpec, value: Any) -> Any:
    """
    Validate and normalise one value.

    Parameters
    ----------
    spec : ParamSpec
        The parameter's rule.
    value : Any
        The proposed value (numbers may be int or float, arrays any sequence).

    Returns
    -------
    Any
        The value in its canonical type (float, int, bool, str, list of float / str).

    Raises
    ------
    ParameterError
        Naming the parameter and the broken rule.

    """
    n = spec.name
    if spec.kind == 'double':
        return _number(spec, value, n)
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{n}: must be an integer, got {value!r}')
        _number(spec, value, n)
        return int(value)
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(f'{n}: must be true or false, got {value!r}')
        return value
    if spec.kind == 'string':
        if not isinstance(value, str):
            raise ParameterError(f'{n}: must be a string, got {value!r}')
        if spec.choices is not None and value not in spec.choices:
            raise ParameterError(
                f'{n}: must be one of {", ".join(spec.choices)}, got {value!r}')
        return value
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise ParameterError(f'{n}: must be an array, got {value!r}')
    values = list(value)
    if spec.length is not None and len(values) != spec.length:
        raise ParameterError(
            f'{n}: must have exactly {spec.length} entries, got {len(values)}')
    if spec.kind == 'string_array':
        if not all(isinstance(x, str) for x in values):
            raise ParameterError(f'{n}: entries must be strings, got {values!r}')
        return values
    out = [_number(spec, x, f'{n}[{i}]') for i, x in enumerate(values)]
    if spec.choices is not None and any(x not in spec.choices for x in out):
        raise ParameterError(f'{n}: entries must be one of {spec.choices}, got {out}')
    return out


def spec_table(specs: Sequence[ParamSpec]) -> Dict[str, ParamSpec]:
    """Index a list of specs by name (names must be unique)."""
    table = {s.name: s for s in specs}
    if len(table) != len(specs):
        raise ValueError('duplicate parameter names in a spec table')
    return table


def _param_value(p: Parameter) -> Any:
    v = p.value
    if p.type_ in (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY,
                   Parameter.Type.STRING_ARRAY, Parameter.Type.BOOL_ARRAY):
        v = list(v)
    return v


def _as_double(spec: ParamSpec, p: Parameter) -> Parameter:
    """
    Return ``p`` with its value in the double type its spec declares, where that is lossless.

    ``ros2 param set`` guesses types from YAML: ``[200, 0, ...]`` arrives as an integer array,
    ``[-1.0, 0, ...]`` and ``2e4`` as strings.  Anything that does not convert is returned as
    it is, for the validator to refuse with its reason.
    """
    T = Parameter.Type
    try:
        if spec.kind == 'double' and p.type_ == T.INTEGER:
            return Parameter(p.name, T.DOUBLE, float(p.value))
        if spec.kind == 'double' and p.type_ == T.STRING:
            return Parameter(p.name, T.DOUBLE, float(p.value))
        if spec.kind == 'double_array' and p.type_ == T.INTEGER_ARRAY:
            return Parameter(p.name, T.DOUBLE_ARRAY, [float(x) for x in p.value])
        if spec.kind == 'double_array' and p.type_ == T.STRING:
            items = yaml.safe_load(p.value)
            if isinstance(items, list) and not any(isinstance(x, bool) for x in items):
                return Parameter(p.name, T.DOUBLE_ARRAY, [float(x) for x in items])
    except (TypeError, ValueError, yaml.YAMLError):
        pass
    return p


def declare_all(node: Node, specs: Sequence[ParamSpec],
                cross_check: Optional[Callable[[Dict[str, Any]], None]] = None,
                on_change: Optional[Callable[[Dict[str, Any]], None]] = None) -> Dict[str, Any]:
    """
    Declare a node's parameters, validate the start-up values and guard every change.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    specs : sequence of ParamSpec
        The table.
    cross_check : callable, optional
        Called with the full proposed value dict (old values updated by the change); raise
        ValueError to refuse a combination (e.g. a config the core rejects).
    on_change : callable, optional
        Called with the full accepted value dict after a successful change.

    Returns
    -------
    dict
        The validated start-up values by name.

    Raises
    ------
    ParameterError
        If a start-up value breaks its rule.

    """
    table = spec_table(specs)
    values: Dict[str, Any] = {}
    retyped = []
    for s in specs:
        p = node.declare_parameter(s.name, s.default, s.descriptor())
        values[s.name] = check(s, _param_value(p))
        q = _as_double(s, p)
        if q is not p:
            retyped.append(q)
    if retyped:
        # Integers from a params file or an override are stored as the declared doubles.
        node.set_parameters(retyped)
    if cross_check is not None:
        cross_check(dict(values))

    def on_set(params: List[Parameter]) -> SetParametersResult:
        proposed = dict(values)
        try:
            for p in params:
                spec = table.get(p.name)
                if spec is None:
                    continue
                if p.type_ == Parameter.Type.NOT_SET:
                    raise ParameterError(f'{p.name}: cannot be undeclared')
                proposed[p.name] = check(spec, _param_value(p))
            if cross_check is not None:
                cross_check(dict(proposed))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        values.update(proposed)
        if on_change is not None:
            on_change(dict(values))
        return SetParametersResult(successful=True)

    def pre_set(params: List[Parameter]) -> List[Parameter]:
        # ros2 param set sends [200, 0, ...] as an integer array; store the declared doubles.
        return [_as_double(table[p.name], p) if p.name in table else p for p in params]

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    return values
