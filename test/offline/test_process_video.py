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
silpose process-video: the synthetic room as one video file per camera.

Rendered frames written with cv2.VideoWriter (FFV1, lossless, so the silhouettes are those of the
bag tests): a run that estimates the poses with stamps k / fps, a background video beside the
recording with a per-camera offset, --write-images, --resume, bad input, and sizes that disagree
with the calibration.
"""

import json
from types import SimpleNamespace

import cv2
import numpy as np
from process_bag_scene import N_EMPTY, params_file, read_csv, render
import pytest
from silpose_ros import bag as b
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.offline import process_video as pv
from silpose_ros.offline import video_reader as vr
from silpose_ros.offline.settings import ProcessBagError
from tf_checks import check_tf_topics


FPS = 25.0
NS = 40_000_000  # 1 / FPS in ns


def write_video(path, images, fourcc='FFV1'):
    h, w = images[0].shape[:2]
    path.parent.mkdir(parents=True, exist_ok=True)
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), FPS, (w, h))
    assert out.isOpened()
    for img in images:
        out.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    out.release()
    return path


@pytest.fixture(scope='module')
def scene(world):
    model, rig = world
    poses = sample_poses(model, rig, 3, seed=3)
    return poses, render(world, poses)


@pytest.fixture(scope='module')
def folder(scene, tmp_path_factory):
    """INPUT/<camera>.avi: N_EMPTY empty frames, then the 3 poses."""
    _, frames = scene
    root = tmp_path_factory.mktemp('videos')
    for cam, seq in frames.items():
        write_video(root / f'{cam}.avi', [img for _, img in seq])
    return root


def _run(argv, capsys):
    rc = pv.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_estimates_the_poses_with_stamps_from_the_frame_rate(
    folder, scene, world, tmp_path, capsys
):
    poses, _ = scene
    model, rig = world
    out = tmp_path / 'out'
    rc, printed, err = _run([folder, out, '--params', params_file(tmp_path), '--csv',
                             tmp_path / 'f.csv', '--json', tmp_path / 's.json',
                             '--silhouettes'], capsys)
    assert rc == 0, err
    assert '3 estimated' in printed and f'{N_EMPTY} background' in printed
    assert 'silpose process-video: ok' in printed
    assert '25 fps (from the files)' in err
    stamps = [k * NS for k in range(N_EMPTY, N_EMPTY + 3)]
    with b.open_reader(out) as r:
        js = list(r.messages(['/joint_states'], decode=True))
        assert [m.log_time_ns for m in js] == stamps
        assert [stamp_to_ns(m.msg.header.stamp) for m in js] == stamps
        for m, truth in zip(js, poses):
            q = np.asarray(m.msg.position)
            assert np.linalg.norm(q[:2] - truth[:2]) < 0.15, (q[:3], truth[:3])
        for m in r.messages(decode=True):
            assert m.log_time_ns in stamps
            if hasattr(m.msg, 'header'):
                assert stamp_to_ns(m.msg.header.stamp) == m.log_time_ns
        assert r.topics[f'/silhouettes/{rig[0].name}'].count == 3
    assert [int(row['stamp_ns']) for row in read_csv(tmp_path / 'f.csv')] == stamps
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['sets_estimated'] == 3 and s['fps'] == FPS and s['exit_code'] == 0
    assert s['images_read'] == {c.name: N_EMPTY + 3 for c in rig}


def test_background_video_offsets_write_images_and_resume(scene, world, tmp_path, capsys):
    """A separate empty-room video, a camera that started 2 frames early, the image bag, resume."""
    _, frames = scene
    model, rig = world
    late = rig[1].name
    rec = tmp_path / 'rec'
    for cam, seq in frames.items():
        imgs = [img for _, img in seq]
        write_video(rec / cam / 'background.avi', imgs[:N_EMPTY])
        lead = imgs[:2] if cam == late else []  # two extra frames before the others' first
        write_video(rec / cam / 'video.avi', lead + imgs[N_EMPTY:])
    (rec / rig[0].name / 'checkerboard.avi').write_bytes(b'')  # ignored: video.avi is named
    out, images = tmp_path / 'out', tmp_path / 'images'
    argv = [rec, out, '--params', params_file(tmp_path), '--offset', f'{late}=2', '--fps', 10,
            '--start-time', 100, '--csv', tmp_path / 'f.csv', '--write-images', images]
    rc, printed, err = _run(argv + ['--frames', 1], capsys)
    assert rc == 0, err
    assert 'first 5 frames of the background videos' in err and '1 estimated' in printed
    rc, printed, err = _run(argv + ['--resume'], capsys)
    assert rc == 0, err
    assert '1 already in the output' in printed and '2 estimated' in printed
    stamps = [100_000_000_000 + k * 100_000_000 for k in range(3)]
    with b.open_reader(out) as r:
        assert [m.log_time_ns for m in r.messages(['/joint_states'])] == stamps
    # /tf per set as the other topics; /tf_static and /robot_description once, not twice
    assert check_tf_topics(out, model, rig) == 3
    assert [int(row['stamp_ns']) for row in read_csv(tmp_path / 'f.csv')] == stamps
    with b.open_reader(images) as r:
        topic = f'/{late}/image_raw'
        assert r.topics[topic].msgtype == b.IMAGE_TYPE and r.topics[topic].count == 3
        got = [b.image_to_array(m.msg) for m in r.messages([topic], decode=True)]
        assert [stamp_to_ns(m.msg.header.stamp) for m in r.messages([topic], decode=True)] \
            == stamps
    # the offset paired the late camera's third frame with the others' first
    assert np.array_equal(got[0], frames[late][N_EMPTY][1])
    with np.load(images.with_name('images.background.npz')) as z:
        assert z[late].shape == (N_EMPTY, 480, 640, 3)


def test_a_video_that_ends_early_leaves_its_camera_out_of_the_later_sets(scene, tmp_path, capsys):
    """As process-bag: the sets go on from the other cameras while min_cameras remain."""
    _, frames = scene
    cams = list(frames)
    short = tmp_path / 'videos'
    for cam, seq in frames.items():
        write_video(short / f'{cam}.avi', [img for _, img in seq][:N_EMPTY + 1 if cam == cams[2]
                                                                  else None])
    base = [short, tmp_path / 'out', '--params', params_file(tmp_path), '--quiet']
    rc, printed, err = _run(base + ['--csv', tmp_path / 'f.csv', '--json', tmp_path / 's.json'],
                            capsys)
    s = json.loads((tmp_path / 's.json').read_text())
    assert rc == 0 and s['sets_estimated'] == 3 and s['degraded_sets'] == 2, err
    assert s['sets_without_camera'] == {cams[2]: 2} and '3 estimated (2 degraded' in printed
    assert [r['cameras_missing'] for r in read_csv(tmp_path / 'f.csv')] == ['', cams[2], cams[2]]
    # with every camera required, the sets end with the shortest video, as before
    rc, printed, err = _run(base + ['--overwrite', '--min-cameras', '4', '--json',
                                    tmp_path / 's4.json'], capsys)
    s = json.loads((tmp_path / 's4.json').read_text())
    assert rc == 0 and s['sets_estimated'] == 1 and s['degraded_sets'] == 0, err
    # the others' frames from the short video's end on, never paired: 2 each
    assert s['images_unsynchronised'] == {'left_over': 6}


def test_bad_input_is_refused_naming_camera_and_file(folder, world, tmp_path, capsys):
    _, rig = world
    cam = rig[2].name
    p = params_file(tmp_path)
    rc, _, err = _run([folder, tmp_path / 'o1', '--params', p, '--video', f'{cam}=/no/such.mp4'],
                      capsys)
    assert rc == 1 and f'camera {cam}: /no/such.mp4 does not exist' in err
    junk = tmp_path / 'junk.avi'
    junk.write_text('not a video\n')
    rc, _, err = _run([folder, tmp_path / 'o2', '--params', p, '--video', f'{cam}={junk}'],
                      capsys)
    assert rc == 1 and f'camera {cam}: {junk} cannot be read as a video' in err
    part = tmp_path / 'part'
    part.mkdir()
    for c in rig.names[:3]:
        (part / f'{c}.avi').symlink_to(folder / f'{c}.avi')
    rc, _, err = _run([part, tmp_path / 'o3', '--params', p], capsys)
    assert rc == 1 and f'no video file for camera(s) {rig[3].name} in {part}' in err
    assert 'Pass --video CAMERA=FILE' in err
    rc, _, err = _run([folder, tmp_path / 'o3a', '--params', p, '--background-video',
                       f'{rig[0].name}=x.avi'], capsys)
    assert rc == 1 and 'no background video for camera(s)' in err
    assert 'Pass --background-video CAMERA=FILE' in err  # the option there is
    renamed = tmp_path / 'renamed'  # every camera under another name: say where names come from
    renamed.mkdir()
    for k, c in enumerate(rig.names):
        (renamed / f'cam{k + 1:02d}.avi').symlink_to(folder / f'{c}.avi')
    rc, _, err = _run([renamed, tmp_path / 'o3b', '--params', p], capsys)
    assert rc == 1 and "these are the built-in rig's cameras: set rig_file" in err, err
    with pytest.raises(ProcessBagError) as info:
        vr.find_videos(renamed, rig.names, {}, 'video', 'my_rig.yaml')
    assert ('my_rig.yaml names them otherwise: name them after the files with `silpose rig '
            'import ... --names cam01 cam02 cam03 cam04`') in str(info.value)
    rc, _, err = _run([folder, tmp_path / 'o4', '--params', p, '--video', 'nocam=x.avi'], capsys)
    assert rc == 1 and 'nocam' in err
    rc, _, err = _run([tmp_path / 'nothing', tmp_path / 'o5', '--params', p], capsys)
    assert rc == 1 and 'is not a folder (it does not exist)' in err
    rc, _, err = _run([folder, folder / 'inside', '--params', p], capsys)
    assert rc == 1 and 'refusing to write' in err
    assert not any(tmp_path.glob('o[1-5]'))


def test_offsets_and_a_background_range_past_the_end_are_refused_up_front(
    folder, world, tmp_path, capsys
):
    """Found from the containers' frame counts, before a frame is decoded or a file written."""
    _, rig = world
    cam, n = rig[1].name, N_EMPTY + 3
    base = [folder, tmp_path / 'out', '--params', params_file(tmp_path), '--quiet']
    rc, _, err = _run(base + ['--offset', f'{cam}=1000'], capsys)
    assert rc == 1 and len(err.strip().splitlines()) == 1, err
    assert (f'--offset {cam}=1000 leaves camera {cam} no frame to estimate: set 0, the first, '
            f'would take its frame 1000, and {folder / cam}.avi has {n} frames') in err
    rc, _, err = _run(base + ['--offset', f'{cam}=-{n}'], capsys)  # the others start at n
    assert rc == 1 and f'leaves camera {rig[0].name} no frame to estimate: set {n}' in err
    rc, _, err = _run(base + ['--background-range', '500:520'], capsys)
    assert rc == 1 and len(err.strip().splitlines()) == 1, err
    assert (f'--background-range 500:520 is past the end: the recording has {n} frames (the '
            f"containers' frame counts: {rig[0].name} {n}, ") in err
    assert 'give 0 <= START < END within it' in err  # process-bag's words (test_process_bag)
    rc, _, err = _run(base + ['--background-range', f'{n - 1}:{n + 5}'], capsys)  # one set
    assert rc == 1 and '--background-range' in err and 'past the end' in err
    rc, _, err = _run(base + ['--background-range', '4:2'], capsys)
    assert rc == 1 and "--background-range needs 0 <= START < END, got '4:2'" in err
    rc, _, err = _run(base + ['--background-range', '3:4'], capsys)
    assert rc == 1 and '--background-range 3:4 holds one set' in err
    # every set --frames reads is a background set: said, not exit 3 with '0/0 sets'
    rc, _, err = _run(base + ['--background-range', '0:4', '--frames', '4'], capsys)
    assert rc == 1 and ('--frames 4 reads sets 0..3, all in --background-range 0:4, which are '
                        'learnt, not estimated: nothing would be estimated; give --frames 5 or '
                        'more') in err, err
    assert not (tmp_path / 'out').exists()
    # a container without a frame count: left to the reading, as before
    unknown = vr.CameraVideo(cam, folder / f'{cam}.avi', 640, 480, FPS, 0, offset=1000)
    pv._check_lengths([unknown], (500, 520), '500:520')


def test_a_size_unlike_the_calibration_is_refused_or_fitted(folder, scene, world, tmp_path,
                                                            capsys):
    _, frames = scene
    _, rig = world
    cam = rig[3].name
    small = write_video(tmp_path / 'small.avi',
                        [cv2.resize(img, (320, 240), interpolation=cv2.INTER_AREA)
                         for _, img in frames[cam]])
    argv = [folder, tmp_path / 'out', '--params', params_file(tmp_path), '--video',
            f'{cam}={small}']
    rc, _, err = _run(argv, capsys)
    assert rc == 1
    assert f'camera {cam}: {small} is 320x240, its calibration 640x480' in err
    assert '--fit-size' in err
    rc, printed, err = _run(argv + ['--fit-size', 'scale'], capsys)
    assert rc == 0, err
    assert 'scaled to the calibration size' in err and '3 estimated' in printed


def test_odd_portrait_sizes_pad_and_scale():
    """1080x1920 video against a 1088x1920 calibration (the balancing footage): refuse or pad."""
    cam = SimpleNamespace(name='cam01', width=1088, height=1920)
    v = vr.CameraVideo('cam01', vr.Path('cam01.mp4'), 1080, 1920, 60.0, 100)
    with pytest.raises(ProcessBagError) as info:
        vr.check_size(v, cam, None)
    assert 'camera cam01: cam01.mp4 is 1080x1920, its calibration 1088x1920' in str(info.value)
    note = vr.check_size(v, cam, 'pad')
    assert 'padded 8 px at the right' in note
    img = np.full((1920, 1080, 3), 200, np.uint8)
    fitted = vr.fit_frame(img, v)
    assert fitted.shape == (1920, 1088, 3) and (fitted[:, 1080:] == 0).all()
    assert (fitted[:, :1080] == 200).all()
    odd = vr.CameraVideo('c', vr.Path('c.avi'), 486, 644, 25.0, 3)  # 644x486 camera on its side
    with pytest.raises(ProcessBagError, match='would stretch it'):
        vr.check_size(odd, SimpleNamespace(width=644, height=486), 'scale')


def test_videos_that_all_end_short_of_their_headers_lose_no_frame(tmp_path):
    # studio_4cam_background: all four video.avi give 426 frames, their headers say 428; the
    # summary named cam1 alone and counted 4 'left over' frames that no camera had
    videos = []
    for cam in ('a', 'b', 'c', 'd'):
        v = vr.probe(cam, write_video(tmp_path / f'{cam}.avi',
                                      [np.full((48, 64, 3), 10 * i, np.uint8) for i in range(3)]))
        v.frames += 2  # what the studio's headers promise
        videos.append(v)
    r = vr.VideoSetReader(videos, FPS, min_cameras=3)
    assert len(list(r.sets())) == 3
    assert r.counters()['images_unsynchronised'] == {}
    assert r.examples['video_ended'] == '; '.join(
        f'{c}: {tmp_path / c}.avi gave 3 frames, its header says 5' for c in 'abcd')


def test_reader_pairs_videos_of_different_sizes(tmp_path):
    """A portrait 486x644 and a landscape 644x486 video, an offset, and the end of the shorter."""
    a = [np.full((644, 486, 3), 10 * i, np.uint8) for i in range(5)]
    c = [np.full((486, 644, 3), 10 * i, np.uint8) for i in range(4)]
    va = vr.probe('a', write_video(tmp_path / 'a.avi', a))
    vc = vr.probe('c', write_video(tmp_path / 'c.avi', c))
    assert (va.width, va.height, vc.width, vc.height) == (486, 644, 644, 486)
    va.offset = 1
    r = vr.VideoSetReader([va, vc], FPS)
    sets = list(r.sets())
    assert [s.stamp for s in sets] == [0, NS, 2 * NS, 3 * NS]
    assert [s.items[0][1].shape for s in sets] == [(644, 486, 3)] * 4
    assert [int(s.items[0][1].mean()) for s in sets] == [10, 20, 30, 40]
    assert [int(s.items[1][1].mean()) for s in sets] == [0, 10, 20, 30]
    assert r.counters()['images_read'] == {'a': 4, 'c': 4}
    skipped = vr.VideoSetReader([va, vc], FPS, skip={0, NS}, limit=3)
    assert [s.items is None for s in skipped.sets()] == [True, True, False]
