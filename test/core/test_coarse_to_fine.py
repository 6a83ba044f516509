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
The coarse-to-fine silhouette path (``refine_band``), without ROS.

The block kernel against the whole-image one, the path against the camera-resolution path on a
rendered room and on a distorted camera, and the errors of bad parameters.
"""

from dataclasses import replace

import cv2
import numpy as np
import pytest
from silpose_ros.core.background import (
    BackgroundError,
    BackgroundModel,
    BackgroundParams,
    BackgroundSizeError,
)
from silpose_ros.core.background_kernels import HAVE_NUMBA
from silpose_ros.core.extractor import SilhouetteExtractor


BACKENDS = ['numpy'] + (['numba'] if HAVE_NUMBA else [])


def _frames_and_image(h=96, w=130, seed=0):
    """Textured empty frames and an image with a blob, a soft-edged bar, a shadow and noise."""
    rng = np.random.default_rng(seed)
    base = rng.normal(110, 20, (h, w, 3)).clip(0, 255)
    frames = np.stack([(base + rng.normal(0, 3, base.shape)).clip(0, 255) for _ in range(8)])
    img = base + rng.normal(0, 3, base.shape)
    img[20:70, 40:80] = (200, 60, 50)
    img[30:34, 80:120] = 0.5 * img[30:34, 80:120] + 0.5 * np.array([40, 200, 90])  # half cover
    img[75:90, 10:60] *= 0.6  # a cast shadow
    return frames.astype(np.uint8), img.clip(0, 255).astype(np.uint8)


@pytest.mark.parametrize('backend', BACKENDS)
def test_block_coverage_is_the_whole_image_decision_per_block(backend):
    frames, img = _frames_and_image()
    m = BackgroundModel(backend=backend).learn(frames)
    fg = m.foreground(img)
    # an uneven grid (blocks of 4 or 5 rows, 4 or 5 columns), as a non-integer scale makes
    ys = np.rint(np.arange(23) * 96 / 22).astype(int)
    xs = np.rint(np.arange(30) * 130 / 29).astype(int)
    assert set(np.diff(ys)) == {4, 5} and set(np.diff(xs)) == {4, 5}
    rng = np.random.default_rng(1)
    by, bx = rng.integers(0, 22, 300), rng.integers(0, 29, 300)  # repeats too
    got = m.block_coverage(img, ys, xs, by, bx)
    want = [fg[ys[r]:ys[r + 1], xs[c]:xs[c + 1]].mean() for r, c in zip(by, bx)]
    assert got.dtype == np.float32 and np.array_equal(got, np.float32(want))
    assert 0 < (got > 0).mean() < 1  # background, foreground and partly covered blocks
    whole = m.block_coverage(img, [0, 96], [0, 130], [0], [0])
    assert whole[0] == np.float32(fg.mean())
    assert m.block_coverage(img, ys, xs, [], []).shape == (0,)


def test_block_coverage_refuses_a_grid_that_does_not_tile_the_image():
    frames, img = _frames_and_image()
    m = BackgroundModel().learn(frames)
    with pytest.raises(BackgroundError, match='ys must rise from 0 to 96'):
        m.block_coverage(img, [0, 50, 90], [0, 130], [0], [0])
    with pytest.raises(BackgroundError, match='xs must rise'):
        m.block_coverage(img, [0, 96], [0, 70, 60, 130], [0], [0])
    with pytest.raises(BackgroundError, match='inside its 1 cells'):
        m.block_coverage(img, [0, 96], [0, 130], [0], [1])
    with pytest.raises(BackgroundError, match='2 rows, 1 cols'):
        m.block_coverage(img, [0, 96], [0, 130], [0, 0], [0])
    with pytest.raises(BackgroundError, match='no background learnt'):
        BackgroundModel().block_coverage(img, [0, 96], [0, 130], [0], [0])


def _distorted_camera():
    from silpose_ros.core.cameras import load_rig

    cam = load_rig(None)[0]
    return replace(cam, raw=replace(cam.raw, D=np.array([-0.12, 0.03, 0.0, 0.0, 0.0])))


def test_coarse_to_fine_is_the_default_and_learns_at_the_camera_resolution():
    cam = _distorted_camera()
    rng = np.random.default_rng(0)
    frames = rng.integers(90, 110, (6, cam.height, cam.width, 3), dtype=np.uint8)
    img = frames[0].copy()
    img[100:300, 200:280] = 250
    img[150:154, 280:420] = 160  # thin arms: one model pixel wide
    img[300:420, 231:235] = 160
    paths = {}
    for name, scale, band in (('full', 1.0, 0), ('coarse', 0.0, 0), ('fine', 0.0, 2)):
        ex = SilhouetteExtractor(cam, 160, 120, scale=scale)
        ex.learn(frames, BackgroundParams(refine_band=band))
        paths[name] = ex.process(img) > 0
    assert BackgroundParams().refine_band == 2
    assert ex.refine and ex.model.shape == (480, 640, 3)
    assert ex.coarse_model().shape == (120, 160, 3)
    soft = ex.coverage(img)
    assert soft.dtype == np.uint8 and 0 < ((soft > 0) & (soft < 255)).sum()

    def iou(a, b):
        return (a & b).sum() / (a | b).sum()

    assert iou(paths['fine'], paths['full']) > 0.98
    assert iou(paths['fine'], paths['full']) > iou(paths['coarse'], paths['full']) + 0.02
    # a model set from outside (a worker's, process-bag's) gets its coarse twin
    other = SilhouetteExtractor(cam, 160, 120, scale=0)
    other.model = ex.model
    assert np.array_equal(other.process(img), ex.process(img))


def test_coarse_to_fine_matches_the_camera_resolution_path_on_a_rendered_room():
    """Against exact masks of the avatar in the rendered room: as good as background_scale 1."""
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.core.cameras import default_rig, downscale_mask
    from silpose_ros.core.poses import sample_poses
    from silpose_ros.sim.render import Renderer
    from silpose_ros.sim.scene import room_images

    model, rig = AvatarModel.load(), default_rig()
    rng = np.random.default_rng(0)
    empty = [room_images(rig, None, rng, model=model) for _ in range(12)]
    poses = sample_poses(model, rig, 3, seed=11)
    scenes = [room_images(rig, q, rng, model=model) for q in poses]
    with Renderer(rig, model) as ren:
        truth = [[downscale_mask(m, 160, 120) for m in ren.silhouettes(q)] for q in poses]

    def iou(a, b):
        return sum((x & y).sum() for x, y in zip(a, b)) / sum((x | y).sum() for x, y in zip(a, b))

    sils = {}
    for name, scale, band in (('fine', 0.0, 2), ('coarse', 0.0, 0), ('full', 1.0, 0)):
        exs = [SilhouetteExtractor(c, 160, 120, scale=scale) for c in rig]
        for k, ex in enumerate(exs):
            ex.learn([f[k] for f in empty], BackgroundParams(refine_band=band))
        sils[name] = [[ex.process(im) > 0 for ex, im in zip(exs, imgs)] for imgs in scenes]
    # measured: 0.972 .. 0.983 against the camera-resolution path; to the truth 0.969 on
    # average, against 0.969 at camera resolution and 0.960 for the coarse mask alone
    assert min(iou(a, b) for a, b in zip(sils['fine'], sils['full'])) > 0.965
    score = {k: np.mean([iou(a, t) for a, t in zip(v, truth)]) for k, v in sils.items()}
    assert score['fine'] > score['full'] - 0.005 and score['fine'] > score['coarse'] + 0.005


def test_coarse_to_fine_errors_name_the_problem():
    cam = _distorted_camera()
    with pytest.raises(BackgroundError, match="'refine_band' must be in"):
        BackgroundParams(refine_band=17).validated()
    with pytest.raises(BackgroundError, match="'refine_band' must be in"):
        BackgroundParams(refine_band=-1).validated()
    rng = np.random.default_rng(0)
    frames = rng.integers(90, 110, (3, cam.height, cam.width, 3), dtype=np.uint8)
    ex = SilhouetteExtractor(cam, 160, 120, scale=0)
    ex.learn(frames)
    ex.set_params(BackgroundParams(refine_band=1, threshold=1e-3))  # a band change is live
    assert ex.coarse_model().params.threshold == 1e-3
    with pytest.raises(BackgroundError, match='refine_band.*new background'):
        ex.set_params(BackgroundParams(refine_band=0))
    # a model learnt at the model size, handed to a coarse-to-fine extractor
    small = BackgroundModel(cam.name).learn(
        [cv2.resize(f, (160, 120), interpolation=cv2.INTER_AREA) for f in frames])
    ex.model = small
    with pytest.raises(BackgroundSizeError, match='resolution 640x480, this one is 160x120'):
        ex.process(frames[0])
    unlearnt = SilhouetteExtractor(cam, 160, 120, scale=0)
    with pytest.raises(BackgroundSizeError, match='none is learnt yet'):
        unlearnt.process(frames[0])


def test_refine_band_is_a_camera_sync_parameter():
    from silpose_ros.pipeline import params

    p = params.background_params(params.resolve('camera_sync', {}))
    assert p.refine_band == 2
    assert params.background_params(params.resolve('camera_sync', {'refine_band': 0})) \
        .refine_band == 0
    with pytest.raises(params.ParameterError, match='refine_band'):
        params.resolve('camera_sync', {'refine_band': 17})
