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
The table of every parameter of the camera_sync and estimator nodes.

No ROS here. Each :class:`Param` row gives a parameter's name, the node(s) that declare it, its
type, default, range or choices, text, whether it changes at run time and the core field it sets;
:mod:`silpose_ros.pipeline.params` derives the checks, the core configurations and the generated
files from it.
"""

from __future__ import annotations

from dataclasses import dataclass

from silpose_ros.core.avatar_shape import HEIGHT_RANGE
from silpose_ros.core.cameras import WORKING_RESOLUTIONS
from silpose_ros.core.estimator import MODES


CAMERA_SYNC = 'camera_sync'
ESTIMATOR = 'estimator'
NODES = (CAMERA_SYNC, ESTIMATOR)
BOTH = NODES
FRAME_POLICIES = ('latest', 'all')
INTRINSICS_SOURCES = ('file', 'topic', 'auto')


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
        return TYPE_WORDS[self.type]

    def description(self) -> str:
        """
        Return the ParameterDescriptor text.

        The parameter's text, what is allowed and when it applies.
        """
        extra = [f'one of: {", ".join(self.choices)}'] if self.choices else []
        extra.append('changes at run time, from the next frame' if self.live else 'read-only')
        return f'{self.text} ({"; ".join(extra)})'


TYPE_WORDS = {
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
_G_FIT = 'live body fit (~/fit_body): read at each call'


def _p(name, nodes, type_, default, text, rng=None, **kw) -> Param:
    return Param(
        name, (nodes,) if isinstance(nodes, str) else tuple(nodes), type_, default, text, rng, **kw
    )


_S, _E = CAMERA_SYNC, ESTIMATOR
# The shipped avatar's degrees of freedom (silpose_ros/data/avatar.yaml), for the schedule budget.
AVATAR_DOF = 22

PARAMETERS: tuple[Param, ...] = (
    # --- both nodes: the rig and the working resolution must agree
    _p('rig_file', BOTH, str, '', "rig YAML file ('' = the built-in default rig: 4 cameras, "
       '640x480); the same in both nodes', group=_G_IO),
    _p('cameras', BOTH, list, None, 'cameras to use, in order; the first gives the set stamp '
       "(default: the rig's cameras)", rule='cameras', group=_G_IO),
    _p('resolution', BOTH, str, '160x120', 'working resolution of the silhouettes, WIDTHxHEIGHT '
       f'({WORKING_RESOLUTIONS}); camera_sync publishes and the estimator expects it',
       field='EstimatorConfig.resolution', rule='resolution', group=_G_IO),
    _p('image_topic', _S, str, '{camera}/image_raw', 'input topic pattern; {camera} is replaced '
       'by the camera name', rule='pattern', group=_G_IO),
    _p('image_transport', _S, str, 'raw', 'raw: sensor_msgs/Image on image_topic; compressed: '
       'sensor_msgs/CompressedImage (jpeg/png) on <image_topic>/compressed, decoded in the worker',
       choices=('raw', 'compressed'), offline=False, group=_G_IO),
    _p('image_qos', _S, str, 'auto', 'image subscriptions: best_effort (sensor data, '
       'reaches every publisher), auto (reliable, depth 10, while every publisher of the topic '
       'offers reliable, which lost fewest frames in silpose bench --qos; best effort while any '
       'offers best effort, which a reliable subscription cannot receive), or reliable; '
       'qos_overrides.<topic>.subscription.* still win',
       choices=('auto', 'reliable', 'best_effort'), offline=False, group=_G_IO),
    _p('intrinsics_source', BOTH, str, 'auto', "each camera's intrinsics: file (the rig file), "
       "topic (camera_info_topic) or auto (the rig file's where it gives them, else the topic); "
       'the poses always come from the rig file', choices=INTRINSICS_SOURCES, offline=False,
       group=_G_IO),
    _p('camera_info_topic', BOTH, str, '{camera}/camera_info', 'sensor_msgs/CameraInfo topic '
       'pattern of the drivers; {camera} is replaced by the camera name', rule='pattern',
       offline=False, group=_G_IO),
    _p('intrinsics_tolerance', BOTH, float, 0.01, "largest difference of camera_info's K from the "
       "rig file's, as a fraction of the file's fx, before it is reported as a mismatch",
       (0.0, 1.0), offline=False, group=_G_IO),
    _p('silhouette_topic', BOTH, str, 'silhouettes/{camera}', 'silhouette topic pattern '
       "(camera_sync's output, the estimator's input); {camera} is replaced by the camera name",
       rule='pattern', group=_G_IO),
    _p('edge_topic', BOTH, str, 'edges/{camera}', 'edge distance map topic pattern (mono8, the '
       "silhouette's header): camera_sync publishes a set's maps while someone subscribes, the "
       'estimator subscribes while edge_weight > 0; {camera} is replaced by the camera name',
       rule='pattern', offline=False, group=_G_IO),
    _p('avatar_file', _E, str, '', "avatar model YAML ('' = the built-in avatar, 22 DOF)",
       group=_G_IO),
    _p('body_height', _E, float, 0.0, 'body height of the person, m (scales the avatar); 0 = the '
       "avatar file's own height (1.75 for the built-in avatar, the fitted height for a file from "
       f'silpose fit-body); else {HEIGHT_RANGE[0]:g} .. {HEIGHT_RANGE[1]:g} (what the avatar '
       'allows)', rule='body_height', group=_G_IO),
    _p('world_frame', _E, str, 'world', 'frame_id of joint_states and ~/keypoints',
       rule='nonempty', group=_G_IO),
    _p('publish_robot_description', _E, bool, True, 'publish the URDF of the body in use on '
       'robot_description (transient local); false where robot_state_publisher publishes it, as '
       'in the launch file', offline=False, group=_G_IO),
    _p('publish_tf', _E, bool, False, "publish the avatar's link transforms on /tf from its own "
       'forward kinematics, for installs without robot_state_publisher (the launch file runs '
       'robot_state_publisher and keeps this false); needs tf2_msgs, which a ROS install has and '
       'PyPI does not', offline=False, group=_G_IO),
    _p('world_frame', _S, str, 'world', "parent frame of the cameras' static transforms "
       '(world_frame -> <camera>_optical_frame)', rule='nonempty', offline=False, group=_G_IO),
    _p('publish_camera_tf', _S, bool, True, 'publish the rig as static transforms world_frame -> '
       '<camera>_optical_frame on /tf_static (transient local); needs tf2_msgs, which a ROS '
       'install has and PyPI does not', offline=False, group=_G_IO),
    _p('slop', _S, float, 0.02, 'largest stamp difference within a set, s', (0.0, 1.0),
       group=_G_IO),
    # --- live-only plumbing
    _p('queue_size', _S, int, 10, 'images kept per camera while waiting for a set', (1, 1000),
       group=_G_TIMING),
    _p('queue_size', _E, int, 10, 'stamps kept while waiting for a complete set', (1, 1000),
       offline=False, group=_G_TIMING),
    _p('worker_queue', _S, int, 2, 'complete sets waiting for processing; older ones are dropped',
       (1, 100), offline=False, group=_G_TIMING),
    _p('workers', _S, int, 2, 'threads processing the cameras of a set', (1, 64), group=_G_TIMING),
    _p('silent_timeout', BOTH, float, 3.0, 'warn about cameras without input for this long, s',
       (0.1, 3600.0), offline=False, group=_G_TIMING),
    _p('missing_timeout', _S, float, 0.5, 'leave a camera out of the sets once its newest usable '
       'image is this far (in stamps) behind the others and the others have waited this long '
       'for it, s; it is back with its next image', (0.01, 60.0), offline=False, group=_G_TIMING),
    _p('max_clock_offset', _S, float, 0.1, "refuse a camera's images while its clock offset "
       '(stamps against arrival times) exceeds this, s; arrival times also hold the transport '
       'delay of each image, a few ms to tens of ms, so this is wider than the slop',
       (0.001, 60.0), offline=False, group=_G_TIMING),
    _p('min_cameras', BOTH, int, 3, 'fewest cameras a set may have once cameras are missing '
       "(capped at the rig's count, so a rig of that many or fewer needs them all); with fewer, "
       'camera_sync publishes no set, the estimator estimates none and the offline tools '
       'skip the set (too_few_cameras)', (2, 64), group=_G_TIMING),
    _p('diagnostics_period', BOTH, float, 1.0, 'period of /diagnostics, s', (0.05, 60.0),
       offline=False, group=_G_TIMING),
    _p('frame_policy', _E, str, 'latest', 'latest: estimate the newest set, skipping older ones '
       '(live); all: every set in order (replay)', choices=FRAME_POLICIES, live=True,
       offline=False, group=_G_TIMING),
    _p('shard', _E, str, '0/1', "'i/n': this estimator is shard i of n that share one "
       "camera_sync's sets, each set estimated by the one shard a hash of its stamp picks, all "
       "publishing on the same topics; n > 1 needs mode single ('0/1': every set)",
       rule='shard', offline=False, group=_G_TIMING),
    _p('publish_residual_image', _E, bool, True, 'compute ~/residual_image (only while it has '
       'subscribers)', live=True, offline=False, group=_G_TIMING),
    # --- estimator: the live body fit (~/fit_body)
    _p('body_fit_file', _E, str, '', 'where ~/fit_body writes the fitted avatar file, its URDF '
       "beside it ('' = $ROS_HOME/silpose_ros/fitted_avatar.yaml, ROS_HOME ~/.ros when unset)",
       live=True, offline=False, group=_G_FIT),
    _p('body_fit_sets', _E, int, 10, 'sets with the whole person in view that ~/fit_body fits on',
       (5, 1000), live=True, offline=False, group=_G_FIT),
    _p('body_fit_rounds', _E, int, 2, 'shape rounds of ~/fit_body after its height scan',
       (1, 20), live=True, offline=False, group=_G_FIT),
    _p('body_fit_interval', _E, float, 0.5, 'least time between the stamps of two sets ~/fit_body '
       'takes, s (spreads them over the motion)', (0.0, 60.0), live=True, offline=False,
       group=_G_FIT),
    _p('body_fit_timeout', _E, float, 30.0, '~/fit_body collects sets for at most this long, s; '
       'then it fits on those it has (at least 5) or refuses', (0.1, 3600.0), live=True,
       offline=False, group=_G_FIT),
    # --- camera_sync: background
    _p('background_frames', _S, int, 20, 'synchronised sets to learn the background from '
       '(~/capture_background, learn_background_on_start)', (2, 1000), live=True, group=_G_BG),
    _p('background_force', _S, bool, False, 'learn a captured background even when the scene does '
       'not look empty (motion between the frames, or a difference from the background in use); '
       'for the rare studio that needs it', live=True, offline=False, group=_G_BG),
    _p('learn_background_on_start', _S, bool, False, 'capture the background from the first sets '
       'after start (the scene must be empty)', offline=False, group=_G_BG),
    _p('background_dir', _S, str, '', 'load backgrounds at start: <dir>/<camera>/*.png|jpg, '
       "<dir>/<camera>.npz, or one .npz with an array per camera ('' = none)", group=_G_BG),
    _p('background_scale', _S, float, 0.0, 'run the background model on images area-downscaled '
       'by this factor, and rectify the mask at that size (0 = at the working resolution, the '
       'cheapest; 1 = at the camera resolution, the mask rectified there; else 0.05 .. 1; '
       'opening and closing sizes scale with it)', (0.0, 1.0), group=_G_BG),
    _p('refine_band', _S, int, 2, 'with background_scale < 1, coarse to fine: the model also '
       'learns at the camera resolution and re-decides there the pixels of the coarse '
       "silhouette's rim, this many model pixels deep and one outside, and around what the "
       'coarse test took for foreground next to the largest blob; each such pixel becomes the '
       'fraction of its camera pixels found foreground (0 = off: the coarse mask alone; keeps '
       'thin limbs, for about 3.5 core-ms more per set of four 640x480 images and about 1 s '
       'more learning per camera)', (0, 16), field='BackgroundParams.refine_band', group=_G_BG),
    _p('threshold', _S, float, 2e-3, 'per-channel kernel density threshold (8-bit units^-1): a '
       'pixel is foreground when its density is below threshold**channels', (1e-30, 1.0),
       live=True, field='BackgroundParams.threshold', group=_G_BG),
    _p('min_sigma', _S, float, 2.0, 'smallest kernel bandwidth, 8-bit intensity units',
       (0.01, 255.0), live=True, field='BackgroundParams.min_sigma', group=_G_BG),
    _p('max_sigma', _S, float, 40.0, 'largest kernel bandwidth, 8-bit intensity units (>= '
       'min_sigma)', (0.01, 1000.0), live=True, field='BackgroundParams.max_sigma', group=_G_BG),
    _p('max_samples', _S, int, 0, 'evaluate at most this many of the learnt frames per pixel (0 = '
       'all); faster', (0, 100000), live=True, field='BackgroundParams.max_samples', group=_G_BG),
    _p('shadow_suppression', _S, bool, True, 'relabel shadows and mild highlights as background '
       '(chromaticity model, colour cameras only)', live=True,
       field='BackgroundParams.shadow_suppression', group=_G_BG),
    _p('shadow_threshold', _S, float, 2e-3, 'per-channel density threshold of the chromaticity '
       '(shadow) model', (1e-30, 1.0), live=True, field='BackgroundParams.shadow_threshold',
       group=_G_BG),
    _p('shadow_min_ratio', _S, float, 0.5, 'darkest brightness ratio image/background still taken '
       'for a shadow', (0.0, 1.0), live=True, field='BackgroundParams.shadow_min_ratio',
       group=_G_BG),
    _p('shadow_max_ratio', _S, float, 1.1, 'brightest ratio still taken for a mild highlight',
       (1.0, 10.0), live=True, field='BackgroundParams.shadow_max_ratio', group=_G_BG),
    _p('min_chroma_sigma', _S, float, 1.0, 'smallest chromaticity bandwidth (chromaticity * 255)',
       (0.01, 255.0), live=True, field='BackgroundParams.min_chroma_sigma', group=_G_BG),
    _p('open_size', _S, int, 3, 'morphological opening, pixels (0/1 = off)', (0, 101), live=True,
       field='BackgroundParams.open_size', group=_G_CLEAN),
    _p('close_size', _S, int, 7, 'morphological closing, pixels (0/1 = off)', (0, 101), live=True,
       field='BackgroundParams.close_size', group=_G_CLEAN),
    _p('min_blob_fraction', _S, float, 5e-4, 'drop foreground blobs smaller than this fraction of '
       'the image', (0.0, 1.0), live=True, field='BackgroundParams.min_blob_fraction',
       group=_G_CLEAN),
    _p('max_components', _S, int, 3, 'keep at most this many largest blobs (0 = all)', (0, 100000),
       live=True, field='BackgroundParams.max_components', group=_G_CLEAN),
    _p('max_hole_fraction', _S, float, 2e-3, 'fill holes smaller than this fraction of the image '
       '(0 = off)', (0.0, 1.0), live=True, field='BackgroundParams.max_hole_fraction',
       group=_G_CLEAN),
    _p('edge_coverage', _S, float, 0.4, 'a pixel on the rim of the foreground whose colour '
       "distance from the background is below this fraction of its foreground neighbours' "
       'largest is taken for partly covered and dropped (keeps silhouettes from growing half a '
       'pixel at a reduced model size; 0 = off)', (0.0, 1.0), live=True,
       field='BackgroundParams.edge_coverage', group=_G_CLEAN),
    # --- estimator: the schedule
    _p('mode', _E, str, 'tracking', "single: every frame from the silhouettes alone (the paper's "
       "protocol); tracking: start from the previous frame's estimate", choices=MODES, live=True,
       field='EstimatorConfig.mode', group=_G_ANNEAL),
    # nover and nlimit are integers, as in the paper's table; the core takes any multiple > 0 (a
    # float).
    _p('nover', _E, int, 10, 'max tests per temperature step = nover * DOF (paper: 2..50); a '
       'schedule whose chains would need more than 1 GiB is refused', (1, 1000), live=True,
       field='AnnealConfig.nover', group=_G_ANNEAL),
    _p('nlimit', _E, int, 5, 'a temperature step ends after nlimit * DOF accepted moves; the run '
       'stops after a step below 0.2 * nlimit * DOF', (1, 10000), live=True,
       field='AnnealConfig.nlimit', group=_G_ANNEAL),
    _p('cooling', _E, float, 0.9, 'temperature factor per step', (0.01, 0.999), live=True,
       field='AnnealConfig.cooling', group=_G_ANNEAL),
    _p('start_temperature', _E, float, 0.0, 'start temperature of single-mode runs (0 = '
       'automatic, from the residual changes of random moves at the start pose)', (0.0, 1e6),
       live=True, zero_is_auto=True, field='AnnealConfig.start_temperature', group=_G_ANNEAL),
    _p('seed', _E, int, 0, "seed of the annealing's random stream (every set uses it)",
       (0, 2**31 - 1), live=True, field='AnnealConfig.seed', group=_G_ANNEAL),
    _p('restarts', _E, int, 20, 'annealing chains from the best silhouette-derived start poses '
       '(single mode and a tracking re-start); at most heading_candidates', (1, 64), live=True,
       field='EstimatorConfig.restarts', group=_G_SEARCH),
    _p('prune_after_steps', _E, int, 6, 'successive halving: the better half of the chains goes '
       'on after this many temperature steps, then after twice as many, ... (0 = every chain in '
       'full)', (0, 1000), live=True, field='EstimatorConfig.prune_after_steps', group=_G_SEARCH),
    _p('survivors', _E, int, 2, 'chains that successive halving runs to their end', (1, 64),
       live=True, field='EstimatorConfig.survivors', group=_G_SEARCH),
    _p('turned_round_ratio', _E, float, 1.3, 'single mode: refine the winner turned round when '
       "its residual is within this factor of the winner's (0 = never)", (0.0, 100.0), live=True,
       field='EstimatorConfig.turned_round_ratio', group=_G_SEARCH),
    _p('turned_round_gain', _E, float, 0.9, 'the turned-round refinement replaces the winner only '
       'below this factor of its residual', (0.01, 1.0), live=True,
       field='EstimatorConfig.turned_round_gain', group=_G_SEARCH),
    _p('tracking_start_temperature', _E, float, 0.0, 'start temperature in tracking mode (0 = '
       'automatic: the automatic rule times tracking_temperature_factor)', (0.0, 1e6), live=True,
       zero_is_auto=True, field='EstimatorConfig.tracking_start_temperature', group=_G_SEARCH),
    _p('tracking_step_scale', _E, float, 0.4, 'step size factor of the generator in tracking mode '
       '(smaller moves when starting from the last pose)', (0.001, 10.0), live=True,
       field='EstimatorConfig.tracking_step_scale', group=_G_SEARCH),
    # --- estimator: once honoured by process-bag alone, now declared by the node too
    _p('heading_candidates', _E, int, 20, 'evenly spaced headings tried for each start posture',
       (1, 360), live=True, field='EstimatorConfig.heading_candidates', group=_G_ADV),
    _p('tracking_temperature_factor', _E, float, 0.5, 'tracking mode: factor on the automatic '
       'start temperature (also of the turned-round refinement)', (1e-6, 100.0), live=True,
       field='EstimatorConfig.tracking_temperature_factor', group=_G_ADV),
    _p('tracking_swap_check', _E, bool, True, 'tracking mode: every frame, also start from the '
       'previous pose with its arms and its legs swapped left and right and turned round (each '
       'after the posture search)', None, live=True, field='EstimatorConfig.tracking_swap_check',
       group=_G_ADV),
    _p('tracking_velocity_prior', _E, float, 0.0, 'tracking mode: also start from the previous '
       'pose plus this factor times the motion of the last frame (0 = off)', (0.0, 2.0), live=True,
       field='EstimatorConfig.tracking_velocity_prior', group=_G_ADV),
    _p('recovery_residual_ratio', _E, float, 1.1, 'tracking mode: search afresh from the '
       'silhouettes when the residual exceeds this factor times the reference '
       '(recovery_reference; 0 = off)', (0.0, 100.0), live=True,
       field='EstimatorConfig.recovery_residual_ratio', group=_G_ADV),
    _p('recovery_reference', _E, str, 'search', 'tracking mode: what the residual jump is '
       'measured against: search = the lowest residual since the last fresh search, that search '
       'included (does not creep up with a slow drift); median = the median of the last '
       'recovery_window frames', live=True, choices=('search', 'median'),
       field='EstimatorConfig.recovery_reference', group=_G_ADV),
    _p('recovery_window', _E, int, 5, 'tracking mode: frames whose median residual the residual '
       'jump is measured against (recovery_reference median)', (1, 1000), live=True,
       field='EstimatorConfig.recovery_window', group=_G_ADV),
    _p('recovery_max_root_step', _E, float, 0.3, 'tracking mode: search afresh when the root '
       'moves more than this in one frame, m (0 = off)', (0.0, 10.0), live=True,
       field='EstimatorConfig.recovery_max_root_step', group=_G_ADV),
    _p('recovery_max_joint_step', _E, float, 1.0, 'tracking mode: search afresh when a joint (or '
       'the heading) turns more than this in one frame, rad (0 = off)', (0.0, 10.0), live=True,
       field='EstimatorConfig.recovery_max_joint_step', group=_G_ADV),
    _p('recovery_min_limb_support', _E, float, 0.5, 'tracking mode: search afresh when a limb has '
       'less than this share of its points on a silhouette (0 = off)', (0.0, 1.0), live=True,
       field='EstimatorConfig.recovery_min_limb_support', group=_G_ADV),
    _p('recovery_interval', _E, int, 0, 'tracking mode: search afresh at least every this many '
       'frames (0 = never)', (0, 100000), live=True, field='EstimatorConfig.recovery_interval',
       group=_G_ADV),
    _p('recovery_restarts', _E, int, 0, 'tracking mode: chains of a fresh search from the '
       "silhouettes, fewer for a cheaper search than single mode's (0 = restarts)", (0, 64),
       live=True, field='EstimatorConfig.recovery_restarts', group=_G_ADV),
    _p('recovery_margin', _E, float, 0.05, 'tracking mode: a fresh search replaces the tracking '
       "result only when its residual is below (1 - this) times the tracking result's, (1 - twice "
       'this) when the fresh pose jumps from the last pose beyond the root or joint step limits '
       'and further than the tracking result', (0.0, 0.49), live=True,
       field='EstimatorConfig.recovery_margin', group=_G_ADV),
    _p('edge_weight', _E, float, 0.0, "weight of the edge term (the body parts' outlines against "
       'the colour images\' edges, README "A second cue: edges") in a refinement of Eq. 1 + this '
       'x edges after the search; live, the estimator subscribes to edge_topic while this is > 0 '
       '(camera_sync publishes the maps while subscribed), and a set without its maps is Eq. 1 '
       'alone with a WARN on /diagnostics; process-bag and process-video compute the maps '
       "themselves (0 = Eq. 1 alone, the paper's energy)",
       (0.0, 10.0), live=True, field='EstimatorConfig.edge_weight', group=_G_ADV),
    _p('min_silhouette_pixels', _E, int, 20, 'fewest silhouette pixels per camera for a camera to '
       'count; with fewer than two such cameras the set has no person', (0, 1000000), live=True,
       field='EstimatorConfig.min_silhouette_pixels', group=_G_ADV),
    _p('initial_acceptance', _E, float, 0.5, 'automatic start temperature: acceptance probability '
       'of an average worse move at the start pose', (0.001, 0.999), live=True,
       field='AnnealConfig.initial_acceptance', group=_G_ADV),
    _p('random_move_probability', _E, float, 0.2, 'generator: probability of setting a joint to a '
       'uniform value instead of a small change', (0.0, 1.0), live=True,
       field='AnnealConfig.random_move_probability', group=_G_ADV),
    _p('step_scale', _E, float, 1.0, "generator: factor on the joints' typical steps",
       (0.001, 100.0), live=True, field='AnnealConfig.step_scale', group=_G_ADV),
    _p('min_step_factor', _E, float, 0.1, 'generator: the steps shrink with sqrt(T / T0) down to '
       'this factor', (0.001, 1.0), live=True, field='AnnealConfig.min_step_factor', group=_G_ADV),
    _p('min_temperature_ratio', _E, float, 1e-3, 'a run ends once the temperature falls below '
       'this fraction of the start temperature', (1e-12, 0.999), live=True,
       field='AnnealConfig.min_temperature_ratio', group=_G_ADV),
    _p('max_temperature_steps', _E, int, 500, 'a run ends after this many temperature steps at '
       'most', (1, 100000), live=True, field='AnnealConfig.max_temperature_steps', group=_G_ADV),
    _p('max_batch', _E, int, 64, 'proposals evaluated together (speculative batches; the chain is '
       'the same for any value, 1 = one at a time)', (1, 4096), live=True,
       field='AnnealConfig.max_batch', group=_G_ADV),
)
