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
The kernel-density background model, without ROS.

Synthetic scenes with noise, a person-like blob and a cast shadow; files; clean-up; the optional
real studio footage.
"""

from pathlib import Path
import pickle

import cv2
import numpy as np
import pytest
from silpose_ros.core import background
from silpose_ros.core.background import (
    BackgroundError,
    BackgroundModel,
    BackgroundParams,
    BackgroundSizeError,
    clean_mask,
)
from silpose_ros.core.background_files import (
    find_camera_backgrounds, load_camera_backgrounds, load_frames, save_frames
)
from silpose_ros.core.background_kernels import HAVE_NUMBA
from silpose_ros.core.extractor import SilhouetteExtractor


H, W = 240, 320
BACKENDS = ['numpy'] + (['numba'] if HAVE_NUMBA else [])


def _scene(seed=0, n_frames=12, mono=False):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    base = np.stack([70 + 110 * xx / W, 90 + 70 * yy / H, 130 + 0 * xx], -1).astype(np.float64)
    base += cv2.GaussianBlur(rng.normal(0, 14, (H, W, 3)), (0, 0), 1.2)  # static texture

    def noisy(img):
        return np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)

    person = np.zeros((H, W), np.uint8)
    cv2.ellipse(person, (160, 120), (25, 75), 0, 0, 360, 1, -1)
    cv2.circle(person, (160, 35), 14, 1, -1)
    person = person.astype(bool)
    shadow = np.zeros((H, W), bool)
    shadow[175:205, 185:290] = True
    shadow &= ~person
    scene = base.copy()
    scene[shadow] *= 0.6  # a cast shadow: same chromaticity, 60 % brightness
    # red clothes in colour; in mono (where red turns into the background's grey) light clothes
    clothes = [230.0, 225.0, 220.0] if mono else [200.0, 60.0, 55.0]
    scene[person] = np.array(clothes) + rng.normal(0, 8, (person.sum(), 3))
    frames = np.stack([noisy(base) for _ in range(n_frames)])
    img = noisy(scene)
    held_out = noisy(base)
    if mono:
        to_grey = lambda a: cv2.cvtColor(a, cv2.COLOR_RGB2GRAY)  # noqa: E731
        frames = np.stack([to_grey(f) for f in frames])
        img, held_out = to_grey(img), to_grey(held_out)
    return frames, img, held_out, person, shadow


def _recall_precision(mask, truth):
    tp = (mask & truth).sum()
    return tp / truth.sum(), tp / max(mask.sum(), 1)


@pytest.mark.parametrize('backend', BACKENDS)
def test_colour_person_found_shadow_suppressed(backend):
    frames, img, held_out, person, shadow = _scene()
    m = BackgroundModel('cam_a', backend=backend).learn(frames)
    seg = m.segment(img)
    recall, precision = _recall_precision(seg, person)
    assert recall > 0.97 and precision > 0.97, (recall, precision)
    assert (seg & shadow).sum() < 0.02 * shadow.sum()
    assert m.segment(held_out).mean() < 1e-3  # an empty frame stays empty


def test_shadow_is_foreground_without_suppression():
    frames, img, _, person, shadow = _scene()
    m = BackgroundModel(shadow_suppression=False).learn(frames)
    assert (m.segment(img) & shadow).sum() > 0.9 * shadow.sum()


def test_bright_object_with_background_chromaticity_is_not_a_shadow():
    # a white-ish object in front of the bluish-grey background: same chromaticity direction is
    # impossible to tell from a shadow only by hue, the brightness ratio bound keeps it
    frames, img, *_ = _scene()
    obj = np.zeros((H, W), bool)
    obj[20:60, 20:70] = True
    img = img.copy()
    img[obj] = np.clip(img[obj].astype(int) * 2, 0, 255).astype(np.uint8)
    seg = BackgroundModel().learn(frames).segment(img)
    assert seg[obj].mean() > 0.95


@pytest.mark.parametrize('backend', BACKENDS)
def test_mono(backend):
    frames, img, held_out, person, shadow = _scene(mono=True)
    m = BackgroundModel('mono_cam', backend=backend).learn(frames)
    assert m.shape == (H, W)
    recall, precision = _recall_precision(m.segment(img) & ~shadow, person)
    assert recall > 0.95 and precision > 0.95
    assert m.segment(held_out).mean() < 1e-3


def test_backends_agree_with_the_density_definition():
    frames, img, *_ = _scene(seed=4)
    ref = BackgroundModel(shadow_suppression=False, backend='numpy').learn(frames)
    thr = ref.params.threshold**3
    dens = ref.density(img)
    raw = ref.foreground(img)
    clear = (
        np.abs(np.log(dens + 1e-300) - np.log(thr)) > 1e-3
    )  # away from float32 rounding at the boundary
    assert np.array_equal(raw[clear], (dens < thr)[clear])
    for backend in BACKENDS:
        m = BackgroundModel(backend=backend).learn(frames)
        n = BackgroundModel(backend='numpy').learn(frames)
        assert (m.foreground(img) != n.foreground(img)).mean() < 1e-4


def test_bandwidth_from_median_absolute_deviation():
    rng = np.random.default_rng(1)
    frames = np.clip(100 + rng.normal(0, 6.0, (40, 8, 8)), 0, 255).astype(np.uint8)
    m = BackgroundModel(min_sigma=0.5).learn(frames)
    assert np.median(m.sigma) == pytest.approx(6.0, rel=0.2)
    still = np.full((5, 8, 8), 100, np.uint8)
    assert np.all(BackgroundModel(min_sigma=2.0).learn(still).sigma == 2.0)  # clamped, never 0


def test_max_samples_subset_still_segments():
    frames, img, _, person, _ = _scene()
    m = BackgroundModel(max_samples=4).learn(frames)
    recall, precision = _recall_precision(m.segment(img), person)
    assert recall > 0.95 and precision > 0.95


def test_size_mismatch_names_camera_expected_and_got():
    frames, img, *_ = _scene()
    m = BackgroundModel('cam_b').learn(frames)
    with pytest.raises(BackgroundSizeError) as exc:
        m.segment(img[:100])
    msg = str(exc.value)
    assert 'cam_b' in msg and '320x100' in msg and '320x240' in msg
    with pytest.raises(BackgroundSizeError, match='mono'):
        m.segment(img[..., 0])
    with pytest.raises(BackgroundSizeError, match='frame 1'):
        BackgroundModel('cam_b').learn([frames[0], frames[1][:10]])
    with pytest.raises(BackgroundError, match='at least 2'):
        BackgroundModel().learn(frames[:1])
    with pytest.raises(BackgroundError, match='no background learnt'):
        BackgroundModel('cam_c').segment(img)


def test_bad_parameters_name_the_parameter():
    with pytest.raises(BackgroundError, match="'threshold'"):
        BackgroundModel(threshold=0.0)
    with pytest.raises(BackgroundError, match="'shadow_min_ratio'"):
        BackgroundModel(shadow_min_ratio=1.5)
    with pytest.raises(TypeError):
        BackgroundModel(no_such_parameter=1)


def test_set_params_relearns():
    frames, img, *_ = _scene()
    m = BackgroundModel().learn(frames)
    before = m.foreground(img).sum()
    m.set_params(threshold=1e-30)  # nothing is that unlikely: all background
    assert m.foreground(img).sum() < before
    assert isinstance(m.params, BackgroundParams) and m.params.threshold == 1e-30


def _decisions(m, img):
    """Return every mask and per-block fraction the model gives for ``img``."""
    ys, xs = np.arange(0, H + 1, 4), np.arange(0, W + 1, 4)
    by, bx = np.nonzero(np.ones((H // 4, W // 4), bool))
    mask, raw = m.segment(img, with_raw=True)
    return mask, raw, m.block_coverage(img, ys, xs, by, bx)


@pytest.mark.parametrize('backend', BACKENDS)
def test_model_memory_is_one_layout_of_byte_samples(backend):
    # Before issue 13's leftover, a model held both backends' layouts, a float32 copy of the
    # bandwidths and of the sample mean, and the learnt frames beside the samples: 2 N C + 134
    # bytes a pixel (254 here, 78 MB at 640x480). One layout of byte samples stays under N C + 72.
    frames, img, *_ = _scene(n_frames=20)
    n, c, pixels = 20, 3, H * W
    bound = pixels * (n * c + 72)
    m = BackgroundModel(backend=backend).learn(frames)
    assert m._samples.dtype == np.uint8 and m.nbytes < bound < pixels * (2 * n * c + 134)
    np.testing.assert_array_equal(m.frames, frames)  # rebuilt from the samples, exactly
    assert m.n_frames == n and m.frames.dtype == np.uint8
    before = _decisions(m, img)  # edge_coverage's mean is made now, and kept
    copy = pickle.loads(pickle.dumps(m))  # what a process-bag --jobs worker gets
    assert len(pickle.dumps(m)) < bound and copy.nbytes < bound
    for a, b in zip(before, _decisions(copy, img)):
        np.testing.assert_array_equal(a, b)
    # mono: no shadow test, so no chromaticity tables (old: 2 N + 98 bytes a pixel)
    mono = BackgroundModel(backend=backend).learn(_scene(n_frames=20, mono=True)[0])
    assert mono.nbytes < pixels * (n + 24) < pixels * (2 * n + 98)
    # 16-bit frames are given back exactly too; other frames are kept as learnt
    f16 = frames.astype(np.uint16) * 250 + 7
    m16 = BackgroundModel(backend=backend).learn(f16)
    assert m16._frames is None and m16.frames.dtype == np.uint16
    np.testing.assert_array_equal(m16.frames, f16)
    m4 = BackgroundModel(backend=backend, max_samples=4).learn(frames)
    assert m4._frames is not None  # 4 of 20 samples cannot give the frames back
    np.testing.assert_array_equal(m4.frames, frames)


@pytest.mark.parametrize('backend', BACKENDS)
def test_byte_and_float_samples_give_identical_masks(backend, monkeypatch):
    frames, img, held_out, *_ = _scene(seed=3)
    as_bytes = BackgroundModel(backend=backend).learn(frames)
    unit = np.float32(255.0)
    # float images in [0, 1] holding 8-bit values are stored as bytes as well ...
    assert BackgroundModel(backend=backend).learn(frames / unit)._samples.dtype == np.uint8
    # ... so keep them float32 here, to compare the two storages
    monkeypatch.setattr(background, 'bytes_if_exact', lambda units: units)
    as_float = BackgroundModel(backend=backend).learn(frames / unit)
    assert as_float._samples.dtype == np.float32
    assert np.array_equal(as_bytes.sigma, as_float.sigma)
    for image in (img, held_out, img / unit):
        for a, b in zip(_decisions(as_bytes, image), _decisions(as_float, image)):
            np.testing.assert_array_equal(a, b)


def test_save_load_npz_and_png_dir(tmp_path):
    frames, img, *_ = _scene(n_frames=5)
    m = BackgroundModel('cam_a').learn(frames)
    m.save(tmp_path / 'bg.npz')
    m.save(tmp_path / 'pngs')
    assert len(list((tmp_path / 'pngs').glob('*.png'))) == 5
    for p in (tmp_path / 'bg.npz', tmp_path / 'pngs'):
        loaded = load_frames(p)
        np.testing.assert_array_equal(loaded, frames)  # PNG is lossless, RGB order kept
        assert np.array_equal(BackgroundModel.from_file(p).segment(img), m.segment(img))
    # jpg directories and mono images load too
    (tmp_path / 'jpg').mkdir()
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / 'jpg' / f'{i}.jpg'), cv2.cvtColor(f, cv2.COLOR_RGB2GRAY))
    assert load_frames(tmp_path / 'jpg').shape == (5, H, W)


def test_load_errors_name_file_expected_and_got(tmp_path):
    frames, *_ = _scene(n_frames=3)
    save_frames(tmp_path / 'd', frames)
    cv2.imwrite(str(tmp_path / 'd' / 'frame_9999.png'), frames[0][:50])
    with pytest.raises(BackgroundSizeError) as exc:
        load_frames(tmp_path / 'd')
    assert (
        'frame_9999.png' in str(exc.value)
        and '320x50' in str(exc.value)
        and '320x240' in str(exc.value)
    )
    with pytest.raises(BackgroundSizeError, match='expected 640x480'):
        load_frames(tmp_path / 'd', expected_shape=(480, 640), name='cam_a')
    with pytest.raises(BackgroundError, match='no such'):
        load_frames(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BackgroundError, match='no background images'):
        load_frames(tmp_path / 'empty')


def test_camera_background_layouts(tmp_path):
    frames, *_ = _scene(n_frames=3)
    save_frames(tmp_path / 'root' / 'cam_a', frames)
    save_frames(tmp_path / 'root' / 'cam_b.npz', frames[..., 0])
    got = load_camera_backgrounds(tmp_path / 'root', ['cam_a', 'cam_b'])
    assert got['cam_a'].shape == (3, H, W, 3) and got['cam_b'].shape == (3, H, W)
    with pytest.raises(BackgroundError, match='cam_c'):
        load_camera_backgrounds(tmp_path / 'root', ['cam_a', 'cam_c'])
    np.savez(tmp_path / 'all.npz', cam_a=frames, cam_b=frames)
    got = load_camera_backgrounds(tmp_path / 'all.npz', ['cam_b'], shapes={'cam_b': (H, W, 3)})
    assert got['cam_b'].shape == frames.shape
    with pytest.raises(BackgroundSizeError, match='cam_b'):
        load_camera_backgrounds(tmp_path / 'all.npz', ['cam_b'], shapes={'cam_b': (480, 640, 3)})
    # found directly too: one .npz is every camera's, any other file is refused
    assert find_camera_backgrounds(tmp_path / 'all.npz', ['cam_a', 'cam_b']) == {
        'cam_a': tmp_path / 'all.npz', 'cam_b': tmp_path / 'all.npz'}
    (tmp_path / 'all.txt').write_text('x')
    with pytest.raises(BackgroundError, match='all.txt: a file but not an .npz'):
        find_camera_backgrounds(tmp_path / 'all.txt', ['cam_a'])


def _damaged_npz_files(tmp_path, frames):
    """Files named .npz that are not readable backgrounds, as a user may meet them."""
    good = tmp_path / 'good.npz'
    np.savez_compressed(good, frames=frames)
    data = good.read_bytes()
    files = {'random bytes': np.random.default_rng(1).bytes(5000), 'empty': b'',
             'truncated': data[: len(data) // 2]}
    damaged = bytearray(data)
    damaged[len(data) // 2: len(data) // 2 + 40] = b'x' * 40  # the CRC no longer matches
    files['damaged'] = bytes(damaged)
    for what, content in files.items():
        (tmp_path / f'{what}.npz').write_bytes(content)
    np.save(tmp_path / 'npy.npy', frames)  # one .npy renamed: not an archive
    (tmp_path / 'npy.npy').rename(tmp_path / 'npy.npz')
    marker = tmp_path / 'unpickled'
    evil = type('Evil', (), {'__reduce__': lambda self: (open, (str(marker), 'w'))})
    np.savez(tmp_path / 'pickled.npz', frames=np.array([evil()], dtype=object))
    return sorted(tmp_path.glob('[!g]*.npz')), marker


def test_a_damaged_npz_is_one_error_naming_the_file(tmp_path):
    """Damaged, truncated or pickled .npz files: a BackgroundError naming the file, no pickle."""
    frames, *_ = _scene(n_frames=2)
    paths, marker = _damaged_npz_files(tmp_path, frames)
    assert len(paths) == 6
    for p in paths:
        for load in (lambda: load_frames(p, name='cam_a'),
                     lambda: load_camera_backgrounds(p, ['frames'])):
            with pytest.raises(BackgroundError) as exc:
                load()
            text = str(exc.value)
            assert str(p) in text and 'not a background .npz' in text, text
            assert 'allow_pickle' not in text and '\n' not in text, text
    assert not marker.exists()  # the pickled object was never loaded
    with pytest.raises(BackgroundError, match='pickled Python objects'):
        load_frames(tmp_path / 'pickled.npz')
    with pytest.raises(BackgroundError, match='truncated or damaged zip'):
        load_frames(tmp_path / 'truncated.npz')
    (tmp_path / 'bg.zip').write_bytes(b'')
    with pytest.raises(BackgroundError, match='bg.zip: a file but not an .npz'):
        load_camera_backgrounds(tmp_path / 'bg.zip', ['cam_a'])


def test_clean_mask():
    m = np.zeros((100, 100), bool)
    m[20:80, 30:70] = True  # the person
    m[50, 50] = False  # a pinhole
    m[40:44, 40:44] = False  # a small hole
    m[60:75, 35:65] = False  # a big hole (between arm and body) must stay
    m[5, 5] = True  # speckle
    m[90:93, 90:93] = True  # small blob
    p = BackgroundParams(
        open_size=0, close_size=0, min_blob_fraction=0.002, max_hole_fraction=0.01
    )
    out = clean_mask(m, p)
    assert out[50, 50] and out[41, 41]
    assert not out[65, 50]
    assert not out[5, 5] and not out[91, 91]
    # a U open to the image border is not a hole, a ring touching the border still has one
    u = np.zeros((60, 60), bool)
    u[0:30, 10:40] = True
    u[0:4, 24:27] = False  # a small notch, open to the top border
    u[40:60, 40:60] = True
    u[48:52, 48:52] = False
    before = u.copy()
    out = clean_mask(u, p)
    assert np.array_equal(u, before)  # the input is left alone
    assert not out[1, 25] and out[50, 50]
    # largest components
    two = np.zeros((100, 100), bool)
    two[10:40, 10:40] = True
    two[60:70, 60:70] = True
    assert (
        clean_mask(two, BackgroundParams(max_components=1, open_size=0, close_size=0))[65, 65] == 0
    )
    assert (
        clean_mask(two, BackgroundParams(max_components=0, open_size=0, close_size=0))[65, 65] == 1
    )


def test_silhouette_extractor_downscales_to_working_resolution():
    from silpose_ros.core.cameras import load_rig

    cam = load_rig(None)[0]
    rng = np.random.default_rng(0)
    frames = rng.integers(90, 110, (4, cam.height, cam.width, 3), dtype=np.uint8)
    img = frames[0].copy()
    img[100:300, 200:280] = 250
    ex = SilhouetteExtractor(cam, 160, 120, BackgroundModel(cam.name).learn(frames))
    sil = ex.process(img)
    assert sil.shape == (120, 160) and sil.dtype == np.uint8 and set(np.unique(sil)) == {0, 255}
    assert sil[25:75, 50:70].all() and sil.sum() / 255 == pytest.approx(50 * 20, rel=0.05)
    with pytest.raises(BackgroundSizeError, match=cam.name):
        ex.process(img[:240, :320])
    # the model at half the camera's resolution gives the same silhouette here
    half = SilhouetteExtractor(cam, 160, 120, scale=0.5)
    half.learn(frames, BackgroundParams(refine_band=0))
    assert half.model.shape == (240, 320, 3)
    assert (half.process(img) != sil).mean() < 0.005


def test_extractor_at_the_working_resolution_matches_the_camera_resolution_path():
    """background_scale 0, refine_band 0: one area downscale, the model at 160x120, one remap."""
    from dataclasses import replace

    from silpose_ros.core.cameras import load_rig

    cam0 = load_rig(None)[0]
    raw = replace(cam0.raw, D=np.array([-0.12, 0.03, 0.0, 0.0, 0.0]))
    cam = replace(cam0, raw=raw)
    assert not cam.raw.is_identity()
    rng = np.random.default_rng(0)
    frames = rng.integers(90, 110, (6, cam.height, cam.width, 3), dtype=np.uint8)
    img = frames[0].copy()
    img[100:300, 200:280] = 250
    full = SilhouetteExtractor(cam, 160, 120, scale=1.0)
    full.learn(frames)
    coarse = BackgroundParams(refine_band=0)
    fast = SilhouetteExtractor(cam, 160, 120, scale=0)
    fast.learn(frames, coarse)
    assert fast.scale == 0.25 and fast.model.shape == (120, 160, 3)
    a, b = full.process(img) > 0, fast.process(img) > 0
    assert a.sum() > 500 and (a & b).sum() / (a | b).sum() > 0.95
    # the remap really moved the block: distortion bends its straight edges
    plain = SilhouetteExtractor(cam0, 160, 120, scale=0)
    plain.learn(frames, coarse)
    corner = frames[1].copy()
    corner[10:150, 10:150] = 250  # near the corner, where the distortion is strongest
    assert (plain.process(corner) != fast.process(corner)).sum() > 20
    # opening and closing sizes are camera pixels, scaled to the nearest odd size
    p = BackgroundParams(open_size=3, close_size=7)
    assert (fast.model_params(p).open_size, fast.model_params(p).close_size) == (1, 1)
    half = SilhouetteExtractor(cam, 160, 120, scale=0.5)
    assert (half.model_params(p).open_size, half.model_params(p).close_size) == (1, 3)
    assert full.model_params(p) == p
    with pytest.raises(BackgroundError, match='working resolution'):
        SilhouetteExtractor(cam, 160, 120, scale=0.01)


def test_edge_coverage_drops_partly_covered_rim_pixels():
    rng = np.random.default_rng(1)
    frames = rng.integers(99, 102, (6, 40, 40, 3), dtype=np.uint8)
    img = frames[0].copy()
    img[10:30, 10:30] = 200  # the person
    img[9, 10:30] = 115  # a rim row 15 % covered
    img[30, 10:30] = 160  # and one 60 % covered
    kw = {'open_size': 0, 'close_size': 0, 'min_blob_fraction': 0.0, 'max_hole_fraction': 0.0}
    off = BackgroundModel(params=BackgroundParams(edge_coverage=0.0, **kw)).learn(frames)
    on = BackgroundModel(params=BackgroundParams(edge_coverage=0.4, **kw)).learn(frames)
    assert off.segment(img)[9, 12:28].all() and off.segment(img)[30, 12:28].all()
    seg = on.segment(img)
    assert not seg[9, 12:28].any() and seg[30, 12:28].all() and seg[10:30, 10:30].all()


STUDIO = (
    Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage' / 'studio_4cam_background'
)


def _read_video(path, n, start=0):
    cap = cv2.VideoCapture(str(path))
    out, i = [], 0
    while len(out) < n:
        ok, f = cap.read()
        if not ok:
            break
        if i >= start:
            out.append(cv2.cvtColor(f, cv2.COLOR_BGR2RGB))
        i += 1
    cap.release()
    return out


@pytest.mark.skipif(
    not STUDIO.is_dir(), reason='real studio footage (../shared/data) not available here'
)
def test_real_studio_footage():
    cam = STUDIO / 'cam2'
    bg = _read_video(cam / 'background.avi', 20)
    person = _read_video(cam / 'video.avi', 1, start=100)
    held_out = _read_video(cam / 'background.avi', 1, start=100)
    if len(bg) < 20 or not person or not held_out:
        pytest.skip('this OpenCV build cannot decode the XVID footage')
    m = BackgroundModel('cam2').learn(bg)
    assert m.segment(held_out[0]).mean() < 0.005
    seg = m.segment(person[0])
    n, labels, stats, _ = cv2.connectedComponentsWithStats(seg.astype(np.uint8))
    largest = stats[1:, cv2.CC_STAT_AREA].max() / seg.size
    assert 0.01 < largest < 0.2  # one seated person, about 3 % of the view
