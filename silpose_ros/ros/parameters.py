# Copyright 2026 silpose_ros developers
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
The nodes' side of the parameter schema (:mod:`silpose_ros.pipeline.params`).

descriptors, declaration with start-up errors that name the parameter and the allowed range, live
checks, and the warning about overrides that are no parameter of the node (a typo in a parameter
file would otherwise be dropped without a word).
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from silpose_ros.pipeline import params as schema


_ROS_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor(p: schema.Param, extra: str = '') -> ParameterDescriptor:
    d = ParameterDescriptor(
        description=p.description() + extra, read_only=not p.live, type=_ROS_TYPES[p.type]
    )
    if p.range is not None:
        lo, hi = p.range
        if p.type is float:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    if p.choices:
        d.additional_constraints = f'one of: {", ".join(p.choices)}'
    return d


def _given(node, name):
    given = getattr(node, '_parameter_overrides', {}).get(name)
    if given is None:
        return None
    value = given.value
    return list(value) if hasattr(value, 'tolist') or isinstance(value, tuple) else value


def declare(node, node_name: str, name: str, default=None, extra: str = ''):
    """
    Declare one schema parameter on ``node``; its value.

    A bad start-up value raises ParameterError with the same message that process-bag gives for it
    in a file.
    """
    p = schema.for_node(node_name)[name]
    given = _given(node, name)
    if given is not None:
        reason = schema.check(p, given)
        if reason:
            raise schema.ParameterError(reason, name, node_name)
    value = schema.default(node_name, name) if default is None else default
    try:
        value = node.declare_parameter(name, value, descriptor(p, extra)).value
    except InvalidParameterTypeException:
        raise schema.ParameterError(
            schema.check(p, given) or f"parameter '{name}' has the wrong type", name, node_name
        ) from None
    except ParameterException as exc:
        raise schema.ParameterError(
            f"parameter '{name}' = {given!r} is invalid, allowed {p.allowed()}: {exc}", name,
            node_name,
        ) from None
    if isinstance(value, tuple) or hasattr(value, 'tolist'):
        value = list(value)
    reason = schema.check(p, value)
    if reason:
        raise schema.ParameterError(reason, name, node_name)
    return value


def declare_all(node, node_name: str, values: dict | None = None, skip=(), **kw) -> dict:
    """
    Declare every schema parameter of ``node_name`` not yet in ``values``/``skip``.

    Name -> value.
    """
    values = dict(values or {})
    for name in schema.for_node(node_name):
        if name in values or name in skip:
            continue
        values[name] = (node.get_parameter(name).value if node.has_parameter(name)  # declare_rig
                        else declare(node, node_name, name, **kw.get(name, {})))
    return values


def check_changes(node_name: str, params) -> str:
    """
    Why a set of live changes is refused ('' if it is not).

    type, range and choices from the schema.
    """
    known = schema.for_node(node_name)
    for prm in params:
        p = known.get(prm.name)
        if p is None:
            continue
        value = prm.value
        if isinstance(value, tuple) or hasattr(value, 'tolist'):
            value = list(value)
        reason = schema.check(p, value)
        if reason:
            return reason
    return ''


# The nodes that share this process with the one declaring (silpose run hosts both): rcl gives a
# -p without a node to each of them, so a name that one of them has is meant for it, not a typo.
# ros.launcher sets it; a node run alone warns of every name it lacks.
HOSTED_WITH: tuple[str, ...] = ()


def warn_unknown_overrides(node, node_name: str) -> list[str]:
    """
    Warn once about every override.

    (parameter file, ``-p``, ``parameter_overrides``) that names no parameter of this node; returns
    their descriptions. Call after the node has declared everything (QoS overrides are declared
    with the publishers and subscriptions).
    """
    overrides = getattr(node, '_parameter_overrides', {})
    undeclared = [n for n in overrides if not node.has_parameter(n)]
    # unknown_keys skips the qos_overrides namespace; an undeclared one there is a topic or policy
    # typo too
    unknown = schema.unknown_keys(
        node_name, [n for n in undeclared if not n.startswith('qos_overrides.')]
    )
    unknown = [n for n in unknown
               if not any(n in schema.for_node(o) for o in HOSTED_WITH if o != node_name)]
    unknown += [n for n in undeclared if n.startswith('qos_overrides.')]
    if unknown:
        node.get_logger().warning(
            f'ignoring parameters that {node_name} does not have: {", ".join(unknown)}'
        )
    return unknown


def declare_rig(node, node_name: str):
    """
    Declare ``rig_file`` and ``cameras``; return (rig_file, cameras, the rig of those cameras).

    A rig file that cannot be loaded, or cameras that are not the rig's, name their parameter.
    """
    from silpose_ros.core.calibration import CalibrationError
    from silpose_ros.core.cameras import load_rig

    rig_file = declare(node, node_name, 'rig_file')
    source = declare(node, node_name, 'intrinsics_source')  # 'file': the rig must give them
    try:
        rig = load_rig(rig_file or None, intrinsics_optional=source != 'file')
    except CalibrationError as exc:
        raise schema.ParameterError(
            f"parameter 'rig_file': {exc}", 'rig_file', node_name) from None
    names = declare(
        node, node_name, 'cameras', default=list(rig.names),
        extra=f'; rig cameras: {", ".join(rig.names)}',
    )
    try:
        rig = rig.select(names)
    except ValueError as exc:
        raise schema.ParameterError(
            f"parameter 'cameras': {exc}; set cameras to names of the rig, or leave it unset to "
            "use all the rig's cameras", 'cameras', node_name,
        ) from None
    for text in rig.warnings:  # suspect, not refused: a camera far out that looks at the scene
        node.get_logger().warning(text)
    return rig_file, list(names), rig
