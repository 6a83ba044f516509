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
The parameters a ``--ros-args`` command line sets: ``-p [node:]name:=value`` and ``--params-file``.

No ROS here. ``silpose run`` checks them through the parameter schema before any node starts, so
a bad value is named as the argument that gave it: the nodes see one merged set of overrides and
cannot tell a ``-p`` from the parameter file read before it. Values are typed as rcl types them
(``20`` an integer, ``20.0`` a double, ``yes`` a bool, a quoted value a string), so a value rcl
would pass to the node as the wrong type is refused here as the wrong type.
"""

from __future__ import annotations

from dataclasses import dataclass
import difflib
import re

from silpose_ros.pipeline.param_table import NODES
from silpose_ros.pipeline.params import for_node, ParameterError, unknown_keys
import yaml


# rcl's options that take the next argument as their value (rcl/arguments.h); the rest are flags.
_WITH_VALUE = ('-r', '--remap', '-p', '--param', '--params-file', '-e', '--enclave',
               '--log-level', '--log-file-name', '--log-config-file')
_TRUE = ('true', 'True', 'TRUE', 'yes', 'Yes', 'YES', 'on', 'On', 'ON', 'y', 'Y')
_FALSE = ('false', 'False', 'FALSE', 'no', 'No', 'NO', 'off', 'Off', 'OFF', 'n', 'N')
# strtol with base 0, as rcl reads an integer: decimal, 0x hexadecimal, 0 octal
_INT = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_FLOAT = re.compile(r'[+-]?(\d+\.?\d*([eE][+-]?\d+)?|\.\d+([eE][+-]?\d+)?|\.?(inf|infinity|nan))',
                    re.IGNORECASE)


@dataclass(frozen=True)
class Override:
    """One ``-p [node:]name:=value`` of a ``--ros-args`` command line."""

    arg: str  # as written: 'estimator:nover:=3'
    node: str  # the node it is for, '' for every node
    name: str
    value: object

    @property
    def label(self) -> str:
        """Return the argument as the user typed it, to start a message with."""
        return f'--ros-args -p {self.arg}'

    def applies_to(self, node: str) -> bool:
        return self.node in ('', node)


def parse(ros_args) -> tuple[list[str], list[Override]]:
    """
    Return (the ``--params-file`` paths, the ``-p`` overrides) of ``ros_args``, in their order.

    ``ros_args`` starts at the first ``--ros-args``; what follows a ``--`` up to the next
    ``--ros-args`` is no ROS argument. A ``-p`` that rcl could not read raises ParameterError
    naming it.
    """
    files, overrides = [], []
    args, i, ros = list(ros_args), 0, False
    while i < len(args):
        arg = args[i]
        i += 1
        if arg in ('--ros-args', '--'):
            ros = arg == '--ros-args'
            continue
        if not ros or arg not in _WITH_VALUE:
            continue
        if i == len(args):
            raise ParameterError(f'--ros-args {arg}: no value after it')
        value, i = args[i], i + 1
        if arg == '--params-file':
            files.append(value)
        elif arg in ('-p', '--param'):
            overrides.append(_override(value))
    return files, overrides


def _override(arg: str) -> Override:
    where = f'--ros-args -p {arg}'
    target, sep, text = arg.partition(':=')
    if not sep or not target or not text:
        raise ParameterError(f'{where}: expected -p NAME:=VALUE, or -p NODE:NAME:=VALUE for one '
                             f'node ({", ".join(NODES)})')
    node, _, name = target.rpartition(':')
    if node and not re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', node):  # rcl refuses it too
        raise ParameterError(f"{where}: NODE must be one node's name ({', '.join(NODES)}), "
                             'without a namespace or a wildcard; leave it out for every node')
    try:
        value = _value(yaml.compose(text))
    except (yaml.YAMLError, ValueError) as exc:
        raise ParameterError(f'{where}: not a parameter value ({exc})') from None
    return Override(arg, node, name, value)


def _value(node):
    """Return the value rcl reads from a YAML node: scalars typed by their text, flat lists."""
    if isinstance(node, yaml.ScalarNode):
        return _scalar(node)
    if not isinstance(node, yaml.SequenceNode):
        raise ValueError('a single value or a [list] of them')
    if not node.value:
        raise ValueError('an empty list has no type')
    if any(not isinstance(n, yaml.ScalarNode) for n in node.value):
        raise ValueError('a list holds single values')
    values = [_scalar(n) for n in node.value]
    if len({type(v) for v in values}) > 1:
        raise ValueError('the values of a list must be of one type')
    return values


def _scalar(node: yaml.ScalarNode):
    text = node.value
    if node.style:  # quoted: a string whatever it holds
        return text
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    bare = text.strip()
    if _INT.fullmatch(bare):
        return int(bare, 8 if re.fullmatch(r'[+-]?0[0-7]+', bare) else 0)
    if _FLOAT.fullmatch(bare):
        word = bare.lstrip('+-.').isalpha()  # YAML's .inf and .nan as Python's inf and nan
        return float(bare.replace('.', '', 1) if word else bare)
    return text


def for_nodes(overrides: list[Override], node: str) -> tuple[dict, dict]:
    """Return ({name: value}, {name: the argument}) of the overrides for ``node``; later win."""
    values, labels = {}, {}
    for o in overrides:
        if o.applies_to(node) and o.name in for_node(node):
            values[o.name], labels[o.name] = o.value, o.label
    return values, labels


def unknown(overrides: list[Override]) -> list[str]:
    """
    Return why each override reaches no parameter: a name no node has, or a node misspelt.

    A ``-p`` for another node (robot_state_publisher) is none of ours and no error; a name for
    every node need only be one node's (``-p nover:=3`` is the estimator's).
    """
    out = []
    for o in overrides:
        if o.node and o.node not in NODES:
            close = difflib.get_close_matches(o.node, list(NODES), n=1, cutoff=0.85)
            if close:
                out.append(f"{o.label}: no node '{o.node}' (did you mean {close[0]}?)")
            continue
        nodes = [o.node] if o.node else list(NODES)
        missing = [k for n in nodes for k in unknown_keys(n, [o.name])]
        if len(missing) == len(nodes):  # no node has it
            best = max(missing, key=len)  # the one with a 'did you mean', if any
            has = 'has' if len(nodes) == 1 else 'have'
            owners = [n for n in NODES if o.name in for_node(n)]
            best += f" (it is {' and '.join(owners)}'s)" if owners else ''
            out.append(f"{o.label}: {' and '.join(nodes)} {has} no parameter {best}")
    return out
