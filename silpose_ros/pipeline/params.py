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
The one parameter schema of the camera_sync and estimator nodes.

No ROS here.

Every parameter is written once, in the table :data:`PARAMETERS`
(:mod:`silpose_ros.pipeline.param_table`): its name, the node(s) that declare it, its
type, default, range or choices, text, whether it changes at run time, and the core field it sets.
Everything else is derived from it:

- the nodes declare their parameters from it (``silpose_ros.ros.parameters`` builds the
  descriptors) and check start-up values and live changes with :func:`check`;
- ``silpose process-bag``, ``silpose demo``, ``silpose run`` and the other tools read parameter
  files with :func:`read_param_files` (one reader for ROS 2 ``node: {ros__parameters: ...}``
  files, or a preset's name: :mod:`silpose_ros.pipeline.presets`);
- the core configurations come from :func:`anneal_config`, :func:`estimator_config` and
  :func:`background_params`, so a file gives the same ``EstimatorConfig`` live and offline;
- the YAML files in ``config/`` are written by :func:`write_config`
  (``silpose params --write-config config``), and ``test/pipeline/test_params.py`` keeps the
  committed ones current.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import difflib
import json
from pathlib import Path
import re
import textwrap

from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.avatar_shape import HEIGHT_RANGE
from silpose_ros.core.background import BackgroundError, BackgroundParams
from silpose_ros.core.cameras import default_rig, working_resolution
from silpose_ros.core.estimator import EstimatorConfig
from silpose_ros.core.files import read_yaml
from silpose_ros.pipeline import shard
from silpose_ros.pipeline.param_table import CAMERA_SYNC, ESTIMATOR, NODES, Param, PARAMETERS
from silpose_ros.pipeline.param_table import FRAME_POLICIES  # noqa: F401 (the estimator node's)
from silpose_ros.pipeline.param_table import TYPE_WORDS
from silpose_ros.pipeline.presets import find_param_file, preset_of, PRESETS


# Declared by rclpy itself or derived from topic names: never reported as unknown in a file.
ROS_BUILTINS = ('use_sim_time', 'start_type_description_service')
ROS_BUILTIN_PREFIXES = ('qos_overrides.',)


class ParameterError(ValueError):
    """
    A bad parameter value; the message names the parameter and what is allowed.

    ``parameter`` (else the one a message "parameter 'NAME' ..." starts with) and ``node`` say
    which, so that a front end can name where the value was set (silpose run: a file's section,
    or a ``-p``).
    """

    def __init__(self, message: str = '', parameter: str = '', node: str = ''):
        super().__init__(message)
        named = re.match(r"parameter '([^']+)'", message)
        self.parameter = parameter or (named.group(1) if named else '')
        self.node = node


class ParamFileError(ValueError):
    """
    A parameter file that cannot be read or is not a ROS 2 parameter file.

    The message names the file.
    """


# The shipped avatar's degrees of freedom (silpose_ros/data/avatar.yaml), for the schedule budget.
AVATAR_DOF = 22


def for_node(node: str) -> dict[str, Param]:
    """Return name -> Param of one node, in declaration order."""
    if node not in NODES:
        raise KeyError(f'no node {node!r}; nodes: {", ".join(NODES)}')
    return {p.name: p for p in PARAMETERS if node in p.nodes}


def default(node: str, name: str):
    p = for_node(node)[name]
    return list(default_rig().names) if p.name == 'cameras' and p.default is None else p.default


def defaults(node: str) -> dict:
    return {name: default(node, name) for name in for_node(node)}


# -------------------------------------------------------------------------------------------
# checks
def _rule_resolution(value):
    working_resolution(value)


def _rule_pattern(value):
    if '{camera}' not in value:
        raise ValueError(f"must contain '{{camera}}', got {value!r}")


def _rule_shard(value):
    shard.parse(value)


def _rule_nonempty(value):
    if not value:
        raise ValueError('must not be empty')


def _rule_body_height(value):
    lo, hi = HEIGHT_RANGE
    if value != 0 and not lo <= value <= hi:
        raise ValueError(
            f"{value!r} must be 0 (the avatar file's own height) or within {lo:g} .. {hi:g} m"
        )


def _rule_cameras(value):
    if not value or len(set(value)) != len(value):
        raise ValueError(f'must be distinct camera names, got {list(value)}')


_RULES = {
    'resolution': _rule_resolution,
    'pattern': _rule_pattern,
    'nonempty': _rule_nonempty,
    'cameras': _rule_cameras,
    'body_height': _rule_body_height,
    'shard': _rule_shard,
}


def _type_ok(p: Param, value) -> bool:
    if p.type is list:
        return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    if p.type is float:
        return isinstance(value, float)
    if p.type is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, p.type)


def check(p: Param, value) -> str:
    """
    Why ``value`` is not allowed for ``p``.

    ('' if it is), naming the parameter and the allowed values.
    """
    if not _type_ok(p, value):
        return (
            f"parameter '{p.name}' = {value!r} has the wrong type: "
            f'expected {TYPE_WORDS[p.type]} ({p.text})'
        )
    if p.range is not None and not p.range[0] <= value <= p.range[1]:
        return (
            f"parameter '{p.name}' = {value!r} is out of range: allowed {p.allowed()} ({p.text})"
        )
    if p.choices is not None and value not in p.choices:
        return f"parameter '{p.name}' = {value!r} must be {p.allowed()}"
    if p.rule:
        try:
            _RULES[p.rule](value)
        except ValueError as exc:
            return f"parameter '{p.name}': {exc}"
    return ''


def resolve(node: str, given: dict, *, base: dict | None = None,
            where: dict | None = None) -> dict:
    """
    Every parameter of ``node``.

    ``given`` over ``base`` over the schema's defaults, each value checked. Unknown names in
    ``given`` are left to :func:`unknown_keys`; a bad value raises ParameterError, which starts
    with what set it: ``where[name]`` ('a.yaml: estimator', '--resolution'), else ``node``.
    """
    schema = for_node(node)
    where = where or {}
    values = {**defaults(node), **(base or {})}
    for name, value in given.items():
        p = schema.get(name)
        if p is None:
            continue
        if isinstance(value, tuple):
            value = list(value)
        reason = check(p, value)
        if reason:
            raise ParameterError(f'{where.get(name, node)}: {reason}', name, node)
        values[name] = value
    return values


def unknown_keys(node: str, names) -> list[str]:
    """
    Return the names that are no parameter of ``node``, each with its closest match.

    ('nvoer (did you mean nover?)').
    """
    out = []
    for name, close in _unknown(node, names):
        out.append(f'{name} (did you mean {close}?)' if close else name)
    return out


def _unknown(node: str, names) -> list[tuple[str, str]]:
    """Return (name, its closest parameter or '') for the names that are no parameter of node."""
    known = for_node(node)
    out = []
    for name in map(str, names):  # a YAML key may be a number, true or null
        if name in known or name in ROS_BUILTINS or name.startswith(ROS_BUILTIN_PREFIXES):
            continue
        if name == ROS_BUILTIN_PREFIXES[0].rstrip('.'):  # qos_overrides: {...} in a file
            continue
        close = difflib.get_close_matches(name, list(known), n=1)
        out.append((name, close[0] if close else ''))
    return out


# ------------------------------------------------------------------------------------------- core
# configs
def core_value(p: Param, value):
    """
    Return a parameter's value as its core field wants it.

    The one place where 0 becomes 'automatic' (None).
    """
    if p.zero_is_auto and value == 0:
        return None
    if p.field == 'EstimatorConfig.resolution':
        return working_resolution(value)
    if p.type is int and p.core_class == 'AnnealConfig' and p.core_name in ('nover', 'nlimit'):
        return float(value)
    return value


def core_fields(node: str, values: dict, core_class: str) -> dict:
    """
    {core field: value} of ``core_class`` from ``node``'s parameter values.

    (only those given).
    """
    schema = for_node(node)
    return {
        schema[k].core_name: core_value(schema[k], v)
        for k, v in values.items()
        if k in schema and schema[k].core_class == core_class
    }


def anneal_config(values: dict) -> AnnealConfig:
    return AnnealConfig(**core_fields(ESTIMATOR, values, 'AnnealConfig'))


def estimator_config(values: dict) -> EstimatorConfig:
    """
    Return the validated EstimatorConfig of the estimator's parameter values.

    ParameterError if they conflict.
    """
    fields = core_fields(ESTIMATOR, values, 'EstimatorConfig')
    reason = shard.conflict(values)  # shards share sets in single mode only
    if reason:
        raise ParameterError(f'estimator parameters: {reason}')
    try:
        config = EstimatorConfig(anneal=anneal_config(values), **fields).validate()
        # the shipped avatar's degrees of freedom; an avatar file of its own is checked again by
        # the estimator that loads it
        config.check_budget(AVATAR_DOF)
        return config
    except (ValueError, TypeError) as exc:
        raise ParameterError(f'estimator parameters: {exc}') from None


def background_params(values: dict) -> BackgroundParams:
    """
    Return the validated BackgroundParams of camera_sync's parameter values.

    ParameterError if they conflict.
    """
    try:
        return BackgroundParams(**core_fields(CAMERA_SYNC, values, 'BackgroundParams')).validated()
    except (BackgroundError, TypeError) as exc:
        raise ParameterError(f'camera_sync parameters: {exc}') from None


# ------------------------------------------------------------------------------------------- files
def node_section(data, node: str, where: str, found: dict | None = None) -> dict:
    """
    ``ros__parameters`` for ``node`` in a loaded ROS 2 parameter file.

    ``/**`` first, then ``node``, ``/node`` or ``/<namespace>/node`` (later ones win, as in rcl).
    ``found`` receives {name: the section key, as written, that set it}.
    """
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParamFileError(
            f"{where}: not a ROS 2 parameter file (expected 'node_name: {{ros__parameters: "
            "...}}' at the top level)"
        )
    out = {}
    for key in sorted(data, key=lambda k: 0 if str(k).strip('/') == '**' else 1):
        name = str(key).strip('/')
        if name != '**' and name.split('/')[-1] != node:
            continue
        body = data[key]
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters', {}), dict):
            raise ParamFileError(f"{where}: section '{key}' must hold 'ros__parameters: {{...}}'")
        _refuse_stray_keys(body, key, where)
        out.update(body.get('ros__parameters') or {})
        if found is not None:
            found.update(dict.fromkeys(body.get('ros__parameters') or {}, str(key)))
    return out


def _refuse_stray_keys(body: dict, key, where: str) -> None:
    """
    Refuse keys of a node's section that are not under its ``ros__parameters``.

    Such a key is a parameter indented one level too shallow, or a section without
    ``ros__parameters``; read as nothing, it would be dropped without a word (rcl refuses it too).
    A mapping that holds ``ros__parameters`` is a node nested in this namespace, not a stray key.
    """
    stray = [
        str(k) for k, v in body.items()
        if k != 'ros__parameters' and not (isinstance(v, dict) and 'ros__parameters' in v)
    ]
    if not stray:
        return
    if 'ros__parameters' in body:
        what, fix = 'beside', 'indent them one level deeper'
    else:
        what, fix = 'but no', "add the 'ros__parameters:' line and indent them under it"
    raise ParamFileError(
        f"{where}: section '{key}' has {', '.join(stray)} {what} 'ros__parameters:'; a node's "
        f"parameters go under it ('{key}:' / '  ros__parameters:' / '    {stray[0]}: ...'): "
        f'{fix}'
    )


@dataclass
class ParamFiles:
    """
    What parameter files say per node (later files win), before defaults.

    And what they got wrong.
    """

    given: dict  # node -> {name: value}
    unknown: list  # 'camera_sync.bogus (file)' for every key that is no parameter of its node
    notes: list  # files that held nothing for these nodes
    sources: dict = field(default_factory=dict)  # node -> {name: the file that set it last}
    typos: list = field(default_factory=list)  # (file, node or None for a section, key, closest)
    # node -> {name: the section of sources' file that set it: '/**', '/camera_sync', ...}
    sections: dict = field(default_factory=dict)

    def refuse_unknown(self, flag: str = '--allow-unknown-params') -> None:
        """
        Raise ParamFileError naming every unknown key of a node's section, unless there is none.

        Each is named with its file, section and closest parameter; ``flag`` is the option that
        lets the run go on without them. (Sections of other nodes are no error, a launch file's
        robot_state_publisher say, nor are keys of ``/**``, which every node reads.)
        """
        if not self.typos:
            return
        parts = []
        for path, node, key, close in self.typos:
            hint = f' (did you mean {close}?)' if close else ''
            if node is None:  # a section named almost like a node
                parts.append(f"{path}: section '{key}' is no node's{hint}")
            else:
                parts.append(f"{path}: section '{node}': unknown parameter '{key}'{hint}")
        raise ParamFileError(
            '; '.join(parts) + f'; correct the key, or pass {flag} to ignore it'
        )

    def labels(self, node: str) -> dict:
        """
        Return {name: 'FILE: SECTION'} for the values the files give ``node`` (the last file's).

        SECTION is the one that set the value (``/**`` is no section of ``node``'s name).
        """
        sections = self.sections.get(node, {})
        return {
            name: f'{path}: {sections.get(name, node)}'
            for name, path in self.sources.get(node, {}).items()
        }

    def values(self, node: str, overrides: dict | None = None,
               override_labels: dict | None = None) -> dict:
        """
        Every parameter of ``node``.

        ``overrides`` over the files over the defaults, each checked; a bad value from a file
        names that file and section once ('FILE: node: parameter ...'), one from ``overrides``
        what ``override_labels`` calls it ('--cameras'), else ``node``.
        """
        overrides = overrides or {}
        where = {k: v for k, v in self.labels(node).items() if k not in overrides}
        where.update(override_labels or {})
        return resolve(node, {**self.given.get(node, {}), **overrides}, where=where)


def _own_section(data, node: str, where: str) -> dict:
    """Return what the sections named after ``node`` (not ``/**``) set."""
    if not isinstance(data, dict):
        return {}
    return node_section({k: v for k, v in data.items() if str(k).strip('/') != '**'}, node, where)


def _misspelt_sections(data, nodes) -> list[tuple[str, str]]:
    """
    Return (section, node) for the top-level keys spelt almost like a node's name.

    Another node's section (robot_state_publisher) is no error, but 'camerasync' or 'estimater'
    is a typo whose parameters would be dropped.
    """
    if not isinstance(data, dict):
        return []
    out = []
    for key in map(str, data):
        name = key.strip('/').split('/')[-1]
        if name in nodes or name == '**':
            continue
        close = difflib.get_close_matches(name, list(nodes), n=1, cutoff=0.85)
        if close:
            out.append((key, close[0]))
    return out


def read_param_files(paths, nodes=NODES) -> ParamFiles:
    """
    Read parameter files, or presets by name (:func:`find_param_file`); later ones win.

    A preset by name sets its own keys (:data:`PRESETS`); its file's other values are the
    defaults, which only fill what the files before it left unset: ``--params studio.yaml
    --params balanced`` keeps the studio's rig_file.
    """
    given = {n: {} for n in nodes}
    sources = {n: {} for n in nodes}
    found = {n: {} for n in nodes}
    unknown, notes, typos = [], [], []
    for value in paths or ():
        try:
            path = find_param_file(value)  # a file, or a preset's name
        except FileNotFoundError as exc:
            raise ParamFileError(str(exc)) from None
        preset = preset_of(value)
        data = read_yaml(path, 'parameter file', ParamFileError)
        sections = {n: node_section(data, n, str(path), found[n]) for n in nodes}
        if not any(sections.values()):
            notes.append(f'{path}: no {" or ".join(nodes)} section; nothing used from it')
        typos += [(str(path), None, k, close) for k, close in _misspelt_sections(data, nodes)]
        for n, sec in sections.items():
            unknown += [f'{n}.{k} ({path})' for k in unknown_keys(n, sec)]
            own = _own_section(data, n, str(path))  # /** may hold other nodes' keys
            typos += [(str(path), n, k, close) for k, close in _unknown(n, own)]
            if preset is not None:
                own_keys = PRESETS[preset][1]
                sec = {k: v for k, v in sec.items() if k in own_keys or k not in given[n]}
            given[n].update(sec)
            sources[n].update(dict.fromkeys(sec, str(path)))
    return ParamFiles(given, unknown, notes, sources, typos, found)


# -------------------------------------------------------------------------------------------
# generated files (the presets: silpose_ros/pipeline/presets.py)
# Left unset in the presets (a comment shows the default rig's value): a preset must work with
# any rig_file, and an unset cameras means all the rig's cameras.
PRESET_UNSET = ('cameras',)
_GENERATED = (
    '# Generated from silpose_ros/pipeline/ (param_table.py, presets.py) by '
    '`silpose params --write-config config`; edit those.'
)


def _yaml_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        text = repr(value)
        if 'e' in text and '.' not in text:  # YAML 1.1 (PyYAML) reads 1e-05 as a string
            mant, exp = text.split('e')
            text = f'{mant}.0e{exp}'
        return text
    if isinstance(value, list):
        return '[' + ', '.join(value) + ']'
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def _section(node: str, values: dict, unset=()) -> list[str]:
    """Return the lines of ``node``'s section; the parameters in ``unset`` only as comments."""
    lines = [f'{node}:', '  ros__parameters:']
    group = None
    for p in for_node(node).values():
        if p.group != group:
            group = p.group
            lines.append(f'    # --- {group}')
        text = p.text + (f'; {p.allowed()}' if p.range or p.choices else '')
        lines += textwrap.wrap(text, 115, initial_indent='    # ', subsequent_indent='    #   ')
        if p.name in unset:
            value = _yaml_value(values[p.name])
            lines.append(f"    # {p.name}: {value}   # unset: all the rig's")
        else:
            lines.append(f'    {p.name}: {_yaml_value(values[p.name])}')
    return lines


def config_files() -> dict[str, str]:
    """
    File name -> text of every file in config/.

    Each node's defaults, and the presets for both nodes.
    """
    files = {}
    for node in NODES:
        use = f'ros2 run silpose_ros {node} --ros-args --params-file config/{node}.yaml'
        head = [
            f'# Parameters of the {node} node, all at their defaults.',
            _GENERATED,
            f'# Use: {use}',
            '# Types matter: integers without a decimal point, floating-point values with one '
            '(0.0, not 0).',
        ]
        files[f'{node}.yaml'] = '\n'.join(head + _section(node, defaults(node))) + '\n'
    for name, (what, values) in PRESETS.items():
        head = [
            f'# Preset "{name}": {what}',
            _GENERATED,
            '# One file configures a whole run (both nodes); every --params takes the name:',
            f'#   silpose run --params {name}',
            '#   ros2 launch silpose_ros silpose.launch.py params_file:=$(ros2 pkg prefix '
            'silpose_ros)/share/'
            f'silpose_ros/config/preset_{name}.yaml',
        ]
        body = []
        for node in NODES:
            body += _section(
                node,
                {**defaults(node), **{k: v for k, v in values.items() if k in for_node(node)}},
                unset=PRESET_UNSET,
            )
        files[f'preset_{name}.yaml'] = '\n'.join(head + body) + '\n'
    return files


def write_config(directory) -> list[Path]:
    """Write :func:`config_files` into ``directory``; the paths written."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in config_files().items():
        (out / name).write_text(text)
        written.append(out / name)
    return written
