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
The parameter schema without ROS.

Every entry is well formed, its default agrees with the core field it sets, its range is one the
core accepts, bad values and unknown keys are named, one reader handles ROS 2 parameter files, and
the committed config/ files are the ones the schema generates.
"""

import dataclasses
from pathlib import Path

import pytest
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.background import BackgroundParams
from silpose_ros.core.estimator import EstimatorConfig
from silpose_ros.pipeline import params as P
import yaml


ROOT = Path(__file__).resolve().parents[2]
CORE = {
    'AnnealConfig': AnnealConfig,
    'EstimatorConfig': EstimatorConfig,
    'BackgroundParams': BackgroundParams,
}
# Where the user-facing default differs from the core dataclass's on purpose. The core keeps the
# paper's protocol, which Table 1 (silpose bench) measures; the nodes and process-bag start in
# tracking mode.
DELIBERATE = {'mode': ('tracking', 'single')}


def test_entries_are_well_formed_and_unique_per_node():
    seen = set()
    for p in P.PARAMETERS:
        assert p.nodes and set(p.nodes) <= set(P.NODES), p.name
        for node in p.nodes:
            assert (node, p.name) not in seen, f'{node}.{p.name} twice'
            seen.add((node, p.name))
        assert p.type in (bool, int, float, str, list) and p.text and p.group, p.name
        assert p.default is None or P.check(p, p.default) == '', (p.name, P.check(p, p.default))
        if p.range is not None:
            assert p.type in (int, float) and all(type(v) is p.type for v in p.range), p.name
        assert p.choices is None or p.type is str, p.name
        if p.field:
            cls, name = p.field.split('.')
            assert name in {f.name for f in dataclasses.fields(CORE[cls])}, p.field


def test_every_core_field_is_a_parameter():
    """
    Nothing the core can be told is left out of the nodes.

    (process-bag once honoured ten keys they lacked).
    """
    fields = {p.field for p in P.PARAMETERS if p.field}
    for cls_name, cls in CORE.items():
        for f in dataclasses.fields(cls):
            if (cls_name, f.name) in {
                ('EstimatorConfig', 'anneal'),
                ('BackgroundParams', 'backend'),
            }:
                # a nested config; the evaluation backend is chosen by the machine, not by a user
                continue
            assert f'{cls_name}.{f.name}' in fields, f'{cls_name}.{f.name}'


def test_defaults_agree_with_the_core():
    for p in P.PARAMETERS:
        if not p.field:
            continue
        cls, name = p.field.split('.')
        core = next(f for f in dataclasses.fields(CORE[cls]) if f.name == name)
        core_default = (
            core.default if core.default is not dataclasses.MISSING else core.default_factory()
        )
        if p.name in DELIBERATE:
            assert (p.default, core_default) == DELIBERATE[p.name]
            continue
        assert P.core_value(p, p.default) == core_default, (p.name, p.default, core_default)


def test_the_core_accepts_both_ends_of_every_range():
    """
    A value the schema allows must never be refused later by the core.

    (max_samples once allowed 0..1000 in the node and 0..100000 in the core).
    """
    for node, build in ((P.ESTIMATOR, P.estimator_config), (P.CAMERA_SYNC, P.background_params)):
        for p in P.for_node(node).values():
            if p.range is None or not p.field:
                continue
            for end in p.range:
                values = P.defaults(node)
                values[p.name] = end
                # the checks across fields: restarts <= heading_candidates, min_sigma <= max_sigma
                if p.name == 'restarts':
                    values['heading_candidates'] = max(end, values['heading_candidates'])
                if p.name == 'heading_candidates':
                    values['restarts'] = min(end, values['restarts'])
                if p.name == 'nover':  # the streams' budget: nover x chains (the parameter says)
                    values['restarts'] = 1
                if p.name == 'min_sigma':
                    values['max_sigma'] = max(end, values['max_sigma'])
                if p.name == 'max_sigma':
                    values['min_sigma'] = min(end, values['min_sigma'])
                build(values)


def test_bad_values_name_the_parameter_and_what_is_allowed():
    est = P.for_node(P.ESTIMATOR)
    assert "'nover'" in P.check(est['nover'], 0) and '1 .. 1000' in P.check(est['nover'], 0)
    assert 'integer' in P.check(est['nover'], 2.5)  # nover is an integer everywhere now
    assert 'floating-point' in P.check(est['cooling'], 1)
    assert 'integer' in P.check(est['seed'], True)  # YAML true is no integer
    assert 'single, tracking' in P.check(est['mode'], 'fast')
    assert '160x120' in P.check(est['resolution'], 'big')
    for node in P.NODES:  # the range the parameter's text gives, in both nodes
        p = P.for_node(node)['resolution']
        assert '4:3, width 80..640' in p.text
        for bad in ('100x100', '1000x750', '60x45', '7x5000'):
            assert '4:3, width 80..640' in P.check(p, bad), (node, bad)
        assert P.check(p, '640x480') == P.check(p, '80x60') == ''
    assert '{camera}' in P.check(est['silhouette_topic'], 'silhouettes')
    assert 'empty' in P.check(est['world_frame'], '')
    assert P.check(est['cameras'], ['a', 'b']) == '' and 'distinct' in P.check(
        est['cameras'], ['a', 'a']
    )
    with pytest.raises(P.ParameterError, match="estimator: parameter 'cooling'"):
        P.resolve(P.ESTIMATOR, {'cooling': 2.0})
    with pytest.raises(P.ParameterError, match='heading_candidates'):
        P.estimator_config({**P.defaults(P.ESTIMATOR), 'restarts': 30})


def test_zero_means_automatic_in_one_place():
    cfg = P.estimator_config(P.defaults(P.ESTIMATOR))
    assert cfg.anneal.start_temperature is None and cfg.tracking_start_temperature is None
    cfg = P.estimator_config({**P.defaults(P.ESTIMATOR), 'start_temperature': 0.5, 'nover': 3})
    assert (
        cfg.anneal.start_temperature == 0.5
        and cfg.anneal.nover == 3.0
        and isinstance(cfg.anneal.nover, float)
    )


def test_body_height_zero_is_the_avatar_files_own_height():
    est = P.for_node(P.ESTIMATOR)
    assert est['body_height'].default == 0.0
    assert P.check(est['body_height'], 0.0) == '' and P.check(est['body_height'], 1.83) == ''
    for bad in (0.5, 4.0, -1.0):
        assert "'body_height'" in P.check(est['body_height'], bad)
        assert '0.8 .. 2.4' in P.check(est['body_height'], bad)


def test_unknown_keys_are_named_with_the_closest_parameter():
    assert P.unknown_keys(
        P.ESTIMATOR,
        ['nvoer', 'nover', 'use_sim_time', 'qos_overrides./x.subscription.depth', 'zzz'],
    ) == ['nvoer (did you mean nover?)', 'zzz']
    assert P.unknown_keys(P.ESTIMATOR, ['slop']) == ['slop']  # camera_sync's, not the estimator's


def test_one_reader_for_parameter_files(tmp_path):
    a = tmp_path / 'a.yaml'
    a.write_text(
        "/**:\n  ros__parameters:\n    resolution: '320x240'\n"
        '/rig/camera_sync:\n  ros__parameters:\n    slop: 0.01\n    bogus: 1\n'
        'estimator:\n  ros__parameters:\n    nover: 3\n    nvoer: 4\n'
    )
    b = tmp_path / 'b.yaml'
    b.write_text('estimator:\n  ros__parameters:\n    nover: 7\n')
    c = tmp_path / 'c.yaml'
    c.write_text('other_node:\n  ros__parameters:\n    x: 1\n')
    files = P.read_param_files([a, b, c])
    assert files.given['camera_sync'] == {'resolution': '320x240', 'slop': 0.01, 'bogus': 1}
    assert files.given['estimator'] == {
        'resolution': '320x240',
        'nover': 7,
        'nvoer': 4,
    }  # later files win
    assert files.unknown == [
        f'camera_sync.bogus ({a})',
        f'estimator.nvoer (did you mean nover?) ({a})',
    ]
    assert len(files.notes) == 1 and str(c) in files.notes[0]
    values = files.values('estimator', {'mode': 'single'})
    assert (values['nover'], values['mode'], values['nlimit']) == (7, 'single', 5)
    worse = tmp_path / 'worse.yaml'
    worse.write_text('estimator:\n  ros__parameters:\n    nover: -3\n')
    with pytest.raises(P.ParameterError) as err:  # the file that set it, once, and its section
        P.read_param_files([a, worse]).values('estimator')
    assert str(err.value).startswith(f"{worse}: estimator: parameter 'nover' = -3")
    assert str(a) not in str(err.value)
    with pytest.raises(P.ParameterError, match="^estimator: parameter 'nover'"):
        files.values('estimator', {'nover': 0})  # an override is no file's
    bad = tmp_path / 'bad.yaml'
    bad.write_text('estimator: [1, 2]\n')
    with pytest.raises(P.ParamFileError, match='ros__parameters'):
        P.read_param_files([bad])
    with pytest.raises(P.ParamFileError, match='missing.yaml: no such parameter file'):
        P.read_param_files([tmp_path / 'missing.yaml'])


def test_a_value_is_labelled_with_the_section_that_set_it(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    rig_file: r.yaml\n    resolution: "160x120"\n'
                 '/camera_sync:\n  ros__parameters:\n    resolution: "320x240"\n')
    files = P.read_param_files([f])
    assert files.labels('camera_sync') == {'rig_file': f'{f}: /**',
                                           'resolution': f'{f}: /camera_sync'}
    assert files.labels('estimator') == {'rig_file': f'{f}: /**', 'resolution': f'{f}: /**'}


def test_a_preset_is_read_by_name_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the repository root: config/ is not here
    files = P.read_param_files(['balanced', 'preset_accurate.yaml'])
    assert files.given['estimator']['nover'] == 50 and files.given['estimator']['nlimit'] == 5
    assert Path(files.sources['estimator']['nover']).name == 'preset_accurate.yaml'
    # a path is only that path; a shipped file that is no preset's (estimator.yaml) is not read
    # for a missing file of that name either: that ran with the defaults without a word
    for name in ('balancd', 'config/preset_balanced.yaml', 'estimator.yaml', 'camera_sync.yaml'):
        with pytest.raises(P.ParamFileError) as err:
            P.read_param_files([name])
        assert str(err.value).startswith(f'{name}: no such parameter file, and no preset (the '
                                         'presets: fast, balanced, accurate, live); looked for')
    (tmp_path / 'fast').write_text('estimator:\n  ros__parameters:\n    nover: 7\n')
    assert P.read_param_files(['fast']).given['estimator']['nover'] == 7  # a file wins


def test_a_preset_after_a_file_sets_its_schedule_and_keeps_the_files_rig(tmp_path):
    # a preset file holds every parameter; read whole after the user's file it put rig_file back
    # to the built-in rig, and the errors then spoke of cameras the user does not have
    f = tmp_path / 'studio.yaml'
    f.write_text('camera_sync:\n  ros__parameters:\n    rig_file: /rigs/studio.yaml\n'
                 'estimator:\n  ros__parameters:\n    rig_file: /rigs/studio.yaml\n'
                 '    nover: 7\n    restarts: 5\n')
    files = P.read_param_files([f, 'balanced'])
    est = files.given['estimator']
    assert est['rig_file'] == files.given['camera_sync']['rig_file'] == '/rigs/studio.yaml'
    assert (est['nover'], est['nlimit'], est['restarts']) == (10, 5, 5)  # the preset's, the file's
    assert files.sources['estimator']['rig_file'] == str(f)
    assert Path(files.sources['estimator']['nover']).name == 'preset_balanced.yaml'
    # the preset first: the file wins wherever it speaks, as before
    est = P.read_param_files(['balanced', f]).given['estimator']
    assert (est['rig_file'], est['nover'], est['nlimit']) == ('/rigs/studio.yaml', 7, 5)
    # the shipped file given by its path is the user's file: read whole
    shipped = P.find_param_file('fast')
    est = P.read_param_files([f, shipped]).given['estimator']
    assert (est['rig_file'], est['nover']) == ('', 2)


@pytest.mark.parametrize('text, says', [
    # a parameter one level too shallow, beside ros__parameters: dropped without a word before
    ('camera_sync:\n  ros__parameters:\n    slop: 0.01\n  background_frames: 5\n',
     "section 'camera_sync' has background_frames beside 'ros__parameters:'"),
    # no ros__parameters at all: was reported as 'no camera_sync section'
    ('camera_sync:\n  rig_file: rig.yaml\n',
     "section 'camera_sync' has rig_file but no 'ros__parameters:'"),
    ('/**:\n  ros__parameters: {}\n  rig_file: rig.yaml\n',
     "section '/**' has rig_file beside"),
])
def test_keys_outside_ros__parameters_are_refused_naming_them(tmp_path, text, says):
    f = tmp_path / 'p.yaml'
    f.write_text(text)
    with pytest.raises(P.ParamFileError, match='ros__parameters') as err:
        P.read_param_files([f])
    assert str(f) in str(err.value) and says in str(err.value)


def test_a_nested_node_is_no_stray_key(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('camera_sync:\n  ros__parameters:\n    slop: 0.01\n'
                 '  inner:\n    ros__parameters:\n      x: 1\n')
    assert P.read_param_files([f]).given['camera_sync'] == {'slop': 0.01}


def test_a_misspelt_node_section_is_refused_with_the_node_it_resembles(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('camerasync:\n  ros__parameters:\n    slop: 0.01\n'
                 'robot_state_publisher:\n  ros__parameters:\n    x: 1\n')
    files = P.read_param_files([f])
    with pytest.raises(P.ParamFileError) as err:
        files.refuse_unknown()
    assert f"{f}: section 'camerasync' is no node's (did you mean camera_sync?)" in str(err.value)
    assert 'robot_state_publisher' not in str(err.value)  # another node's section is no error


def test_committed_config_files_are_the_generated_ones():
    """Run `silpose params --write-config config` after changing the schema."""
    files = P.config_files()
    assert set(files) == {p.name for p in (ROOT / 'config').glob('*.yaml')}
    for name, text in files.items():
        assert (ROOT / 'config' / name).read_text() == text, f'config/{name} is stale'


def test_generated_files_hold_every_parameter_and_the_presets_differ_only_in_the_schedule():
    files = {name: yaml.safe_load(text) for name, text in P.config_files().items()}
    for node in P.NODES:
        assert files[f'{node}.yaml'][node]['ros__parameters'] == P.defaults(node)
        for values in files[f'{node}.yaml'][node]['ros__parameters'].values():
            assert values is not None
    rows = {
        'fast': ('160x120', 2, 1),
        'balanced': ('160x120', 10, 5),
        'accurate': ('320x240', 50, 5),
    }
    for preset, (res, nover, nlimit) in rows.items():
        doc = files[f'preset_{preset}.yaml']
        assert set(doc) == set(P.NODES)
        est = doc['estimator']['ros__parameters']
        assert (est['resolution'], est['nover'], est['nlimit']) == (res, nover, nlimit)
        assert doc['camera_sync']['ros__parameters']['resolution'] == res
        for node in P.NODES:
            differ = {
                k for k, v in doc[node]['ros__parameters'].items() if v != P.default(node, k)
            }
            assert differ <= {'resolution', 'nover', 'nlimit'}, (preset, node, differ)
    # the live preset (issue 13): a cheaper tracking schedule, camera_sync at its defaults
    live = files['preset_live.yaml']
    sync = {k: v for k, v in P.defaults('camera_sync').items() if k not in P.PRESET_UNSET}
    assert live['camera_sync']['ros__parameters'] == sync
    est = live['estimator']['ros__parameters']
    differ = {k for k, v in est.items() if v != P.default('estimator', k)}
    assert differ == {'nover', 'nlimit', 'tracking_swap_check', 'recovery_restarts'}, differ
    assert P.estimator_config(est).mode == 'tracking'


def test_every_value_round_trips_through_yaml_with_its_type():
    # PyYAML reads 1e-05 as a string and 1 as an integer: the writer must keep floats floats
    p = P.for_node(P.CAMERA_SYNC)['threshold']
    for value in (1e-05, 1e-30, 0.002, 2.0, 1e6):
        assert yaml.safe_load(f'v: {P._yaml_value(value)}')['v'] == value
        assert P.check(p, yaml.safe_load(f'v: {P._yaml_value(value)}')['v']).find('wrong type') < 0
