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

Every parameter is written once, in :data:`PARAMETERS`: its name, the node(s) that declare it, its
type, default, range or choices, text, whether it changes at run time, and the core field it sets.
Everything else is derived from it:

- the nodes declare their parameters from it (``silpose_ros.ros.parameters`` builds the
  descriptors) and check start-up values and live changes with :func:`check`;
- ``silpose process-bag``, ``silpose demo`` and ``silpose run`` read parameter files with
  :func:`read_param_files` (one reader for ROS 2 ``node: {ros__parameters: ...}`` files);
- the core configurations come from :func:`anneal_config`, :func:`estimator_config` and
  :func:`background_params`, so a file gives the same ``EstimatorConfig`` live and offline;
- the YAML files in ``config/`` are written by :func:`write_config`
  (``silpose params --write-config config``), and ``test/pipeline/test_params.py`` keeps the
  committed ones current.
"""

from __future__ import annotations

from dataclasses import dataclass
import difflib
import json
from pathlib import Path
import textwrap

from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.background import BackgroundError, BackgroundParams
from silpose_ros.core.cameras import default_rig, parse_resolution
from silpose_ros.core.estimator import EstimatorConfig, MODES
from silpose_ros.core.files import read_yaml


CAMERA_SYNC = 'camera_sync'
ESTIMATOR = 'estimator'
NODES = (CAMERA_SYNC, ESTIMATOR)
BOTH = NODES
FRAME_POLICIES = ('latest', 'all')
# Declared by rclpy itself or derived from topic names: never reported as unknown in a file.
ROS_BUILTINS = ('use_sim_time', 'start_type_description_service')
ROS_BUILTIN_PREFIXES = ('qos_overrides.',)


class ParameterError(ValueError):
    """A bad parameter value; the message names the parameter and what is allowed."""


class ParamFileError(ValueError):
    """
    A parameter file that cannot be read or is not a ROS 2 parameter file.

    The message names the file.
    """


@dataclass(frozen=True)
class Param:
    name: str
    nodes: tuple[str, ...]
    type: type  # noqa: A003 (a field, read as p.type) bool, int, float, str, or list (of strings)
    default: object  # None for cameras: the rig's cameras
    text: str
    # inclusive (lo, hi) for int and float
    range: tuple | None = None  # noqa: A003 (a field, read as p.range)
    choices: tuple | None = None  # for str
    live: bool = False  # changes at run time (ros2 param set), from the next set / frame
    field: str | None = (
        None  # 'AnnealConfig.nover', 'EstimatorConfig.mode', 'BackgroundParams.threshold'
    )
    offline: bool = True  # process-bag uses it; False: threads, queues, timers of a live node
    zero_is_auto: bool = (
        False  # ROS parameters cannot be null: 0 stands for the core's None ("automatic")
    )
    rule: str = ''  # a further check by name, see _RULES
    group: str = ''  # heading in the generated files

    @property
    def core_class(self) -> str | None:
        return self.field.split('.')[0] if self.field else None

    @property
    def core_name(self) -> str | None:
        return self.field.split('.')[1] if self.field else None

    def allowed(self) -> str:
        """Return what is allowed, as the start-up errors say it."""
        if self.choices:
            return f'one of {", ".join(self.choices)}'
        if self.range:
            return f'{self.range[0]} .. {self.range[1]}'
        return _TYPE_WORDS[self.type]

    def description(self) -> str:
        """
        Return the ParameterDescriptor text.

        The parameter's text, what is allowed and when it applies.
        """
        extra = [f'one of: {", ".join(self.choices)}'] if self.choices else []
        extra.append('changes at run time, from the next frame' if self.live else 'read-only')
        return f'{self.text} ({"; ".join(extra)})'


_TYPE_WORDS = {
    int: 'an integer',
    float: 'a floating-point number (write 2.0, not 2)',
    str: 'a string',
    bool: 'true or false',
    list: 'a list of strings',
}

_G_IO, _G_TIMING = 'inputs, outputs and frames', 'queues, threads and timers'
_G_BG = (
    'kernel density background model (Elgammal et al. 2000), see silpose_ros/core/background.py'
)
_G_CLEAN = 'clean-up of the silhouettes, pixels and fractions at camera resolution'
_G_ANNEAL = 'annealing schedule (paper section 3.1); these change at run time, from the next frame'
_G_SEARCH = 'start poses, restarts and tracking; these change at run time, from the next frame'
_G_ADV = 'generator and safety limits of the annealing; rarely changed'


def _p(name, nodes, type_, default, text, rng=None, **kw) -> Param:
    return Param(
        name, (nodes,) if isinstance(nodes, str) else tuple(nodes), type_, default, text, rng, **kw
    )


_S, _E = CAMERA_SYNC, ESTIMATOR
# The shipped avatar's degrees of freedom (silpose_ros/data/avatar.yaml), for the schedule budget.
AVATAR_DOF = 22

PARAMETERS: tuple[Param, ...] = (
    # --- both nodes: the rig and the working resolution must agree
    _p(
        'rig_file',
        BOTH,
        str,
        '',
        "rig YAML file ('' = the built-in default rig: 4 cameras, 640x480); the same "
        'in both nodes',
        group=_G_IO,
    ),
    _p(
        'cameras',
        BOTH,
        list,
        None,
        "cameras to use, in order; the first gives the set stamp (default: the rig's cameras)",
        rule='cameras',
        group=_G_IO,
    ),
    _p(
        'resolution',
        BOTH,
        str,
        '160x120',
        'working resolution of the silhouettes, WIDTHxHEIGHT (4:3, width '
        '80..640); camera_sync publishes and the estimator expects it',
        field='EstimatorConfig.resolution',
        rule='resolution',
        group=_G_IO,
    ),
    _p(
        'image_topic',
        _S,
        str,
        '{camera}/image_raw',
        'input topic pattern; {camera} is replaced by the camera name',
        rule='pattern',
        group=_G_IO,
    ),
    _p(
        'silhouette_topic',
        BOTH,
        str,
        'silhouettes/{camera}',
        "silhouette topic pattern (camera_sync's output, "
        "the estimator's input); {camera} is replaced by the camera name",
        rule='pattern',
        group=_G_IO,
    ),
    _p(
        'avatar_file',
        _E,
        str,
        '',
        "avatar model YAML ('' = the built-in avatar, 22 DOF)",
        group=_G_IO,
    ),
    _p(
        'body_height',
        _E,
        float,
        0.0,
        "body height of the person, m (scales the avatar); 0 = the avatar file's own height "
        '(1.75 for the built-in avatar, the fitted height for a file from silpose fit-body); '
        'else 0.8 .. 2.4 (what the avatar allows)',
        rule='body_height',
        group=_G_IO,
    ),
    _p(
        'world_frame',
        _E,
        str,
        'world',
        'frame_id of joint_states and ~/keypoints',
        rule='nonempty',
        group=_G_IO,
    ),
    _p(
        'slop',
        _S,
        float,
        0.02,
        'largest stamp difference within a set, s',
        (0.0, 1.0),
        group=_G_IO,
    ),
    # --- live-only plumbing
    _p(
        'queue_size',
        _S,
        int,
        10,
        'images kept per camera while waiting for a set',
        (1, 1000),
        group=_G_TIMING,
    ),
    _p(
        'queue_size',
        _E,
        int,
        10,
        'stamps kept while waiting for a complete set',
        (1, 1000),
        offline=False,
        group=_G_TIMING,
    ),
    _p(
        'worker_queue',
        _S,
        int,
        2,
        'complete sets waiting for processing; older ones are dropped',
        (1, 100),
        offline=False,
        group=_G_TIMING,
    ),
    _p('workers', _S, int, 2, 'threads processing the cameras of a set', (1, 64), group=_G_TIMING),
    _p(
        'silent_timeout',
        BOTH,
        float,
        3.0,
        'warn about cameras without input for this long, s',
        (0.1, 3600.0),
        offline=False,
        group=_G_TIMING,
    ),
    _p(
        'diagnostics_period',
        BOTH,
        float,
        1.0,
        'period of /diagnostics, s',
        (0.05, 60.0),
        offline=False,
        group=_G_TIMING,
    ),
    _p(
        'frame_policy',
        _E,
        str,
        'latest',
        'latest: estimate the newest set, skipping older ones (live); all: '
        'every set in order (replay)',
        choices=FRAME_POLICIES,
        live=True,
        offline=False,
        group=_G_TIMING,
    ),
    _p(
        'publish_residual_image',
        _E,
        bool,
        True,
        'compute ~/residual_image (only while it has subscribers)',
        live=True,
        offline=False,
        group=_G_TIMING,
    ),
    # --- camera_sync: background
    _p(
        'background_frames',
        _S,
        int,
        20,
        'synchronised sets to learn the background from (~/capture_background,'
        ' learn_background_on_start)',
        (2, 1000),
        live=True,
        group=_G_BG,
    ),
    _p(
        'background_force',
        _S,
        bool,
        False,
        'learn a captured background even when the scene does not look empty (motion between the'
        ' frames, or a difference from the background in use); for the rare studio that needs it',
        live=True,
        offline=False,
        group=_G_BG,
    ),
    _p(
        'learn_background_on_start',
        _S,
        bool,
        False,
        'capture the background from the first sets after start (the scene must be empty)',
        offline=False,
        group=_G_BG,
    ),
    _p(
        'background_dir',
        _S,
        str,
        '',
        'load backgrounds at start: <dir>/<camera>/*.png|jpg, <dir>/<camera>.npz, '
        "or one .npz with an array per camera ('' = none)",
        group=_G_BG,
    ),
    _p(
        'background_scale',
        _S,
        float,
        1.0,
        'run the background model on images scaled by this factor (1 = '
        'camera resolution; 0.5 is about 4x cheaper, clean-up sizes then count pixels of the '
        'smaller image)',
        (0.05, 1.0),
        group=_G_BG,
    ),
    _p(
        'threshold',
        _S,
        float,
        2e-3,
        'per-channel kernel density threshold (8-bit units^-1): a pixel is '
        'foreground when its density is below threshold**channels',
        (1e-30, 1.0),
        live=True,
        field='BackgroundParams.threshold',
        group=_G_BG,
    ),
    _p(
        'min_sigma',
        _S,
        float,
        2.0,
        'smallest kernel bandwidth, 8-bit intensity units',
        (0.01, 255.0),
        live=True,
        field='BackgroundParams.min_sigma',
        group=_G_BG,
    ),
    _p(
        'max_sigma',
        _S,
        float,
        40.0,
        'largest kernel bandwidth, 8-bit intensity units (>= min_sigma)',
        (0.01, 1000.0),
        live=True,
        field='BackgroundParams.max_sigma',
        group=_G_BG,
    ),
    _p(
        'max_samples',
        _S,
        int,
        0,
        'evaluate at most this many of the learnt frames per pixel (0 = all); faster',
        (0, 100000),
        live=True,
        field='BackgroundParams.max_samples',
        group=_G_BG,
    ),
    _p(
        'shadow_suppression',
        _S,
        bool,
        True,
        'relabel shadows and mild highlights as background '
        '(chromaticity model, colour cameras only)',
        live=True,
        field='BackgroundParams.shadow_suppression',
        group=_G_BG,
    ),
    _p(
        'shadow_threshold',
        _S,
        float,
        2e-3,
        'per-channel density threshold of the chromaticity (shadow) model',
        (1e-30, 1.0),
        live=True,
        field='BackgroundParams.shadow_threshold',
        group=_G_BG,
    ),
    _p(
        'shadow_min_ratio',
        _S,
        float,
        0.5,
        'darkest brightness ratio image/background still taken for a shadow',
        (0.0, 1.0),
        live=True,
        field='BackgroundParams.shadow_min_ratio',
        group=_G_BG,
    ),
    _p(
        'shadow_max_ratio',
        _S,
        float,
        1.1,
        'brightest ratio still taken for a mild highlight',
        (1.0, 10.0),
        live=True,
        field='BackgroundParams.shadow_max_ratio',
        group=_G_BG,
    ),
    _p(
        'min_chroma_sigma',
        _S,
        float,
        1.0,
        'smallest chromaticity bandwidth (chromaticity * 255)',
        (0.01, 255.0),
        live=True,
        field='BackgroundParams.min_chroma_sigma',
        group=_G_BG,
    ),
    _p(
        'open_size',
        _S,
        int,
        3,
        'morphological opening, pixels (0/1 = off)',
        (0, 101),
        live=True,
        field='BackgroundParams.open_size',
        group=_G_CLEAN,
    ),
    _p(
        'close_size',
        _S,
        int,
        7,
        'morphological closing, pixels (0/1 = off)',
        (0, 101),
        live=True,
        field='BackgroundParams.close_size',
        group=_G_CLEAN,
    ),
    _p(
        'min_blob_fraction',
        _S,
        float,
        5e-4,
        'drop foreground blobs smaller than this fraction of the image',
        (0.0, 1.0),
        live=True,
        field='BackgroundParams.min_blob_fraction',
        group=_G_CLEAN,
    ),
    _p(
        'max_components',
        _S,
        int,
        3,
        'keep at most this many largest blobs (0 = all)',
        (0, 100000),
        live=True,
        field='BackgroundParams.max_components',
        group=_G_CLEAN,
    ),
    _p(
        'max_hole_fraction',
        _S,
        float,
        2e-3,
        'fill holes smaller than this fraction of the image (0 = off)',
        (0.0, 1.0),
        live=True,
        field='BackgroundParams.max_hole_fraction',
        group=_G_CLEAN,
    ),
    # --- estimator: the schedule
    _p(
        'mode',
        _E,
        str,
        'tracking',
        "single: every frame from the silhouettes alone (the paper's protocol); "
        "tracking: start from the previous frame's estimate",
        choices=MODES,
        live=True,
        field='EstimatorConfig.mode',
        group=_G_ANNEAL,
    ),
    # nover and nlimit are integers, as in the paper's table; the core takes any multiple > 0 (a
    # float).
    _p(
        'nover',
        _E,
        int,
        10,
        'max tests per temperature step = nover * DOF (paper: 2..50); a schedule whose chains'
        ' would need more than 1 GiB is refused',
        (1, 1000),
        live=True,
        field='AnnealConfig.nover',
        group=_G_ANNEAL,
    ),
    _p(
        'nlimit',
        _E,
        int,
        5,
        'a temperature step ends after nlimit * DOF accepted moves; the run stops after a '
        'step below 0.2 * nlimit * DOF',
        (1, 10000),
        live=True,
        field='AnnealConfig.nlimit',
        group=_G_ANNEAL,
    ),
    _p(
        'cooling',
        _E,
        float,
        0.9,
        'temperature factor per step',
        (0.01, 0.999),
        live=True,
        field='AnnealConfig.cooling',
        group=_G_ANNEAL,
    ),
    _p(
        'start_temperature',
        _E,
        float,
        0.0,
        'start temperature of single-mode runs (0 = automatic, from the '
        'residual changes of random moves at the start pose)',
        (0.0, 1e6),
        live=True,
        zero_is_auto=True,
        field='AnnealConfig.start_temperature',
        group=_G_ANNEAL,
    ),
    _p(
        'seed',
        _E,
        int,
        0,
        "seed of the annealing's random stream (every set uses it)",
        (0, 2**31 - 1),
        live=True,
        field='AnnealConfig.seed',
        group=_G_ANNEAL,
    ),
    _p(
        'restarts',
        _E,
        int,
        12,
        'annealing chains from the best silhouette-derived start poses (single mode '
        'and a tracking re-start); at most heading_candidates',
        (1, 64),
        live=True,
        field='EstimatorConfig.restarts',
        group=_G_SEARCH,
    ),
    _p(
        'prune_after_steps',
        _E,
        int,
        6,
        'successive halving: the better half of the chains goes on after this '
        'many temperature steps, then after twice as many, ... (0 = every chain in full)',
        (0, 1000),
        live=True,
        field='EstimatorConfig.prune_after_steps',
        group=_G_SEARCH,
    ),
    _p(
        'survivors',
        _E,
        int,
        2,
        'chains that successive halving runs to their end',
        (1, 64),
        live=True,
        field='EstimatorConfig.survivors',
        group=_G_SEARCH,
    ),
    _p(
        'turned_round_ratio',
        _E,
        float,
        1.3,
        'single mode: refine the winner turned round when its residual is '
        "within this factor of the winner's (0 = never)",
        (0.0, 100.0),
        live=True,
        field='EstimatorConfig.turned_round_ratio',
        group=_G_SEARCH,
    ),
    _p(
        'turned_round_gain',
        _E,
        float,
        0.9,
        'the turned-round refinement replaces the winner only below this factor of its residual',
        (0.01, 1.0),
        live=True,
        field='EstimatorConfig.turned_round_gain',
        group=_G_SEARCH,
    ),
    _p(
        'tracking_start_temperature',
        _E,
        float,
        0.0,
        'start temperature in tracking mode (0 = automatic: the '
        'automatic rule times tracking_temperature_factor)',
        (0.0, 1e6),
        live=True,
        zero_is_auto=True,
        field='EstimatorConfig.tracking_start_temperature',
        group=_G_SEARCH,
    ),
    _p(
        'tracking_step_scale',
        _E,
        float,
        0.4,
        'step size factor of the generator in tracking mode (smaller '
        'moves when starting from the last pose)',
        (0.001, 10.0),
        live=True,
        field='EstimatorConfig.tracking_step_scale',
        group=_G_SEARCH,
    ),
    # --- estimator: once honoured by process-bag alone, now declared by the node too
    _p(
        'heading_candidates',
        _E,
        int,
        16,
        'evenly spaced headings tried for each start posture',
        (1, 360),
        live=True,
        field='EstimatorConfig.heading_candidates',
        group=_G_ADV,
    ),
    _p(
        'tracking_temperature_factor',
        _E,
        float,
        0.1,
        'tracking mode: factor on the automatic start temperature',
        (1e-6, 100.0),
        live=True,
        field='EstimatorConfig.tracking_temperature_factor',
        group=_G_ADV,
    ),
    _p(
        'tracking_swap_check',
        _E,
        bool,
        True,
        'tracking mode: every frame, also start from the previous pose with its arms and its '
        'legs swapped left and right and turned round (each after the posture search)',
        None,
        live=True,
        field='EstimatorConfig.tracking_swap_check',
        group=_G_ADV,
    ),
    _p(
        'tracking_velocity_prior',
        _E,
        float,
        0.0,
        'tracking mode: also start from the previous pose plus this factor times the motion '
        'of the last frame (0 = off)',
        (0.0, 2.0),
        live=True,
        field='EstimatorConfig.tracking_velocity_prior',
        group=_G_ADV,
    ),
    _p(
        'recovery_residual_ratio',
        _E,
        float,
        1.25,
        'tracking mode: search afresh from the silhouettes when the residual exceeds this '
        'factor times the reference (recovery_reference; 0 = off)',
        (0.0, 100.0),
        live=True,
        field='EstimatorConfig.recovery_residual_ratio',
        group=_G_ADV,
    ),
    _p(
        'recovery_reference',
        _E,
        str,
        'search',
        'tracking mode: what the residual jump is measured against: search = the lowest '
        'residual since the last fresh search, that search included (does not creep up with a '
        'slow drift); median = the median of the last recovery_window frames',
        live=True,
        choices=('search', 'median'),  # estimator.RECOVERY_REFERENCES
        field='EstimatorConfig.recovery_reference',
        group=_G_ADV,
    ),
    _p(
        'recovery_window',
        _E,
        int,
        5,
        'tracking mode: frames whose median residual the residual jump is measured against '
        '(recovery_reference median)',
        (1, 1000),
        live=True,
        field='EstimatorConfig.recovery_window',
        group=_G_ADV,
    ),
    _p(
        'recovery_max_root_step',
        _E,
        float,
        0.3,
        'tracking mode: search afresh when the root moves more than this in one frame, m '
        '(0 = off)',
        (0.0, 10.0),
        live=True,
        field='EstimatorConfig.recovery_max_root_step',
        group=_G_ADV,
    ),
    _p(
        'recovery_max_joint_step',
        _E,
        float,
        1.0,
        'tracking mode: search afresh when a joint (or the heading) turns more than this in '
        'one frame, rad (0 = off)',
        (0.0, 10.0),
        live=True,
        field='EstimatorConfig.recovery_max_joint_step',
        group=_G_ADV,
    ),
    _p(
        'recovery_min_limb_support',
        _E,
        float,
        0.5,
        'tracking mode: search afresh when a limb has less than this share of its points on '
        'a silhouette (0 = off)',
        (0.0, 1.0),
        live=True,
        field='EstimatorConfig.recovery_min_limb_support',
        group=_G_ADV,
    ),
    _p(
        'recovery_interval',
        _E,
        int,
        0,
        'tracking mode: search afresh at least every this many frames (0 = never)',
        (0, 100000),
        live=True,
        field='EstimatorConfig.recovery_interval',
        group=_G_ADV,
    ),
    _p(
        'recovery_restarts',
        _E,
        int,
        0,
        'tracking mode: chains of a fresh search from the silhouettes, fewer for a cheaper '
        "search than single mode's (0 = restarts)",
        (0, 64),
        live=True,
        field='EstimatorConfig.recovery_restarts',
        group=_G_ADV,
    ),
    _p(
        'recovery_margin',
        _E,
        float,
        0.05,
        'tracking mode: a fresh search replaces the tracking result only when its residual is '
        "below (1 - this) times the tracking result's, (1 - twice this) when the fresh pose "
        'jumps from the last pose beyond the root or joint step limits and further than the '
        'tracking result',
        (0.0, 0.49),
        live=True,
        field='EstimatorConfig.recovery_margin',
        group=_G_ADV,
    ),
    _p(
        'min_silhouette_pixels',
        _E,
        int,
        20,
        'fewest silhouette pixels per camera for a camera to count; with '
        'fewer than two such cameras the set has no person',
        (0, 1000000),
        live=True,
        field='EstimatorConfig.min_silhouette_pixels',
        group=_G_ADV,
    ),
    _p(
        'initial_acceptance',
        _E,
        float,
        0.5,
        'automatic start temperature: acceptance probability of an '
        'average worse move at the start pose',
        (0.001, 0.999),
        live=True,
        field='AnnealConfig.initial_acceptance',
        group=_G_ADV,
    ),
    _p(
        'random_move_probability',
        _E,
        float,
        0.2,
        'generator: probability of setting a joint to a uniform value instead of a small change',
        (0.0, 1.0),
        live=True,
        field='AnnealConfig.random_move_probability',
        group=_G_ADV,
    ),
    _p(
        'step_scale',
        _E,
        float,
        1.0,
        "generator: factor on the joints' typical steps",
        (0.001, 100.0),
        live=True,
        field='AnnealConfig.step_scale',
        group=_G_ADV,
    ),
    _p(
        'min_step_factor',
        _E,
        float,
        0.1,
        'generator: the steps shrink with sqrt(T / T0) down to this factor',
        (0.001, 1.0),
        live=True,
        field='AnnealConfig.min_step_factor',
        group=_G_ADV,
    ),
    _p(
        'min_temperature_ratio',
        _E,
        float,
        1e-3,
        'a run ends once the temperature falls below this fraction of the start temperature',
        (1e-12, 0.999),
        live=True,
        field='AnnealConfig.min_temperature_ratio',
        group=_G_ADV,
    ),
    _p(
        'max_temperature_steps',
        _E,
        int,
        500,
        'a run ends after this many temperature steps at most',
        (1, 100000),
        live=True,
        field='AnnealConfig.max_temperature_steps',
        group=_G_ADV,
    ),
    _p(
        'max_batch',
        _E,
        int,
        64,
        'proposals evaluated together (speculative batches; the chain is the same '
        'for any value, 1 = one at a time)',
        (1, 4096),
        live=True,
        field='AnnealConfig.max_batch',
        group=_G_ADV,
    ),
)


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
    parse_resolution(value)


def _rule_pattern(value):
    if '{camera}' not in value:
        raise ValueError(f"must contain '{{camera}}', got {value!r}")


def _rule_nonempty(value):
    if not value:
        raise ValueError('must not be empty')


def _rule_body_height(value):
    if value != 0 and not 0.8 <= value <= 2.4:
        raise ValueError(
            f"{value!r} must be 0 (the avatar file's own height) or within 0.8 .. 2.4 m"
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
            f'expected {_TYPE_WORDS[p.type]} ({p.text})'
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


def resolve(node: str, given: dict, *, base: dict | None = None) -> dict:
    """
    Every parameter of ``node``.

    ``given`` over ``base`` over the schema's defaults, each value checked. Unknown names in
    ``given`` are left to :func:`unknown_keys`; a bad value raises ParameterError.
    """
    schema = for_node(node)
    values = {**defaults(node), **(base or {})}
    for name, value in given.items():
        p = schema.get(name)
        if p is None:
            continue
        if isinstance(value, tuple):
            value = list(value)
        reason = check(p, value)
        if reason:
            raise ParameterError(f'{node}: {reason}')
        values[name] = value
    return values


def unknown_keys(node: str, names) -> list[str]:
    """
    Return the names that are no parameter of ``node``, each with its closest match.

    ('nvoer (did you mean nover?)').
    """
    known = for_node(node)
    out = []
    for name in names:
        if name in known or name in ROS_BUILTINS or name.startswith(ROS_BUILTIN_PREFIXES):
            continue
        close = difflib.get_close_matches(name, list(known), n=1)
        out.append(f'{name} (did you mean {close[0]}?)' if close else name)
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
        return parse_resolution(value)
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
def node_section(data, node: str, where: str) -> dict:
    """
    ``ros__parameters`` for ``node`` in a loaded ROS 2 parameter file.

    ``/**`` first, then ``node``, ``/node`` or ``/<namespace>/node`` (later ones win, as in rcl).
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
        out.update(body.get('ros__parameters') or {})
    return out


@dataclass
class ParamFiles:
    """
    What parameter files say per node (later files win), before defaults.

    And what they got wrong.
    """

    given: dict  # node -> {name: value}
    unknown: list  # 'camera_sync.bogus (file)' for every key that is no parameter of its node
    notes: list  # files that held nothing for these nodes

    def values(self, node: str, overrides: dict | None = None) -> dict:
        """
        Every parameter of ``node``.

        ``overrides`` over the files over the defaults, each checked.
        """
        return resolve(node, {**self.given.get(node, {}), **(overrides or {})})


def read_param_files(paths, nodes=NODES) -> ParamFiles:
    given = {n: {} for n in nodes}
    unknown, notes = [], []
    for path in map(Path, paths or ()):
        data = read_yaml(path, 'parameter file', ParamFileError)
        sections = {n: node_section(data, n, str(path)) for n in nodes}
        if not any(sections.values()):
            notes.append(f'{path}: no {" or ".join(nodes)} section; nothing used from it')
        for n, sec in sections.items():
            unknown += [f'{n}.{k} ({path})' for k in unknown_keys(n, sec)]
            given[n].update(sec)
    return ParamFiles(given, unknown, notes)


# -------------------------------------------------------------------------------------------
# generated files Table 1's rows (README): the presets differ from the defaults in these values
# only.
PRESETS = {
    'fast': (
        'Table 1 row 3 (160x120, nover 2, nlimit 1): the cheapest schedule, live tracking.',
        {'resolution': '160x120', 'nover': 2, 'nlimit': 1},
    ),
    'balanced': (
        'Table 1 row 11 (160x120, nover 10, nlimit 5): good accuracy at interactive rates.',
        {'resolution': '160x120', 'nover': 10, 'nlimit': 5},
    ),
    'accurate': (
        "Table 1 row 14 (320x240, nover 50, nlimit 5): the paper's most accurate schedule at a "
        'size '
        'a CPU affords (row 13, 640x480, is 2-4x slower again).',
        {'resolution': '320x240', 'nover': 50, 'nlimit': 5},
    ),
}
_GENERATED = (
    '# Generated from silpose_ros/pipeline/params.py by '
    '`silpose params --write-config config`; edit that.'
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


def _section(node: str, values: dict) -> list[str]:
    lines = [f'{node}:', '  ros__parameters:']
    group = None
    for p in for_node(node).values():
        if p.group != group:
            group = p.group
            lines.append(f'    # --- {group}')
        text = p.text + (f'; {p.allowed()}' if p.range or p.choices else '')
        lines += textwrap.wrap(text, 115, initial_indent='    # ', subsequent_indent='    #   ')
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
            '# One file configures a whole run (both nodes):',
            f'#   silpose run --params config/preset_{name}.yaml',
            '#   ros2 launch silpose_ros silpose.launch.py params_file:=$(ros2 pkg prefix '
            'silpose_ros)/share/'
            f'silpose_ros/config/preset_{name}.yaml',
        ]
        body = []
        for node in NODES:
            body += _section(
                node,
                {**defaults(node), **{k: v for k, v in values.items() if k in for_node(node)}},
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
