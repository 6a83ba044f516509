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

"""A writer interrupted or killed leaves a readable bag, and what repair makes of a damaged one."""

import json
from pathlib import Path
import signal
import subprocess
import sys
import textwrap

from bag_fixtures import synthetic_frames, write_camera_bag
import numpy as np
import pytest
from silpose_ros import bag as b


REPO = Path(__file__).resolve().parents[2]
SHARED_BAGS = REPO.parent / 'shared' / 'data' / 'rosbag2'
STORAGES = ['sqlite3', 'mcap']


def _frames(n=4, w=32, h=24, mono=False):
    return synthetic_frames(n, w, h, mono=mono)


# -------------------------------------------------------------------------------------------------
# interruption


@pytest.mark.parametrize('storage', STORAGES)
def test_exception_inside_with_block_still_closes_the_bag(tmp_path, storage):
    with pytest.raises(KeyboardInterrupt):
        with b.BagWriter(tmp_path / 'bag', storage, flush_interval_s=60) as w:
            for i in range(5):
                w.write('/x', 1000 + i, b.float64_msg(i))
            raise KeyboardInterrupt
    with b.open_reader(tmp_path / 'bag') as r:
        assert r.warnings == [] and [m.msg.data for m in r.messages(decode=True)] == [
            0,
            1,
            2,
            3,
            4,
        ]
    assert sorted(p.name for p in (tmp_path / 'bag').iterdir()) == sorted(
        ['metadata.yaml', f'bag.{"db3" if storage == "sqlite3" else "mcap"}']
    )


_KILL_WRITER = textwrap.dedent("""
    import sys, numpy as np
    from silpose_ros import bag as b
    out, storage = sys.argv[1], sys.argv[2]
    img = np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8)
    # flush only when told: deterministic for the test
    w = b.BagWriter(out, storage, flush_interval_s=-1)
    t0 = 1_700_000_000_000_000_000
    i = 0
    while True:
        t = t0 + i * 10_000_000
        w.write(
            "/cam_front_left/image_raw", t, b.image_msg(img, t, "cam_front_left_optical_frame")
        )
        w.write("/joint_states", t, b.joint_state_msg(["a"], [i * 0.01], t))
        i += 1
        if i % 20 == 0:
            w.flush()
            print("flushed", 2 * i, flush=True)
""")


@pytest.mark.parametrize('storage', STORAGES)
def test_sigkill_mid_write_leaves_a_readable_bag(tmp_path, storage):
    out = tmp_path / 'bag'
    proc = subprocess.Popen(
        [sys.executable, '-c', _KILL_WRITER, str(out), storage],
        stdout=subprocess.PIPE,
        text=True,
        cwd=str(REPO),
    )
    flushed = 0
    try:
        for line in proc.stdout:
            flushed = int(line.split()[1])
            if flushed >= 120:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert flushed >= 120, 'writer subprocess did not get going'
    if storage == 'mcap':
        with pytest.raises(b.BagError, match='repair'):
            b.open_reader(out)
    else:  # the .db3 is consistent up to the last flush as it is
        with b.open_reader(out) as r:
            assert r.message_count >= flushed
    report = b.repair(out)
    assert report['message_count'] >= flushed
    with b.open_reader(out) as r:
        assert r.warnings == []
        n = r.message_count
        assert n >= flushed
        counts = {k: t.count for k, t in r.topics.items()}
        assert set(counts) == {'/cam_front_left/image_raw', '/joint_states'}
        assert abs(counts['/joint_states'] - counts['/cam_front_left/image_raw']) <= 1
        assert r.topics['/joint_states'].type_hash == b.jazzy_typestore().hash_rihs01(
            'sensor_msgs/msg/JointState'
        )
        frames = list(r.images())
        assert all(f.error is None and f.image.shape == (60, 80, 3) for f in frames)
        stamps = [f.stamp_ns for f in frames]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
        js = [m.msg.position[0] for m in r.messages('/joint_states', decode=True)]
        assert np.allclose(js, np.arange(len(js)) * 0.01)
    meta = (out / 'metadata.yaml').read_text()
    assert f'message_count: {n}' in meta


def test_directory_without_metadata_is_read_and_repaired(tmp_path):
    bag = write_camera_bag(tmp_path / 'bag', _frames(n=2))
    (bag / 'metadata.yaml').unlink()
    with b.open_reader(bag) as r:
        assert r.message_count == 8 and any('no metadata.yaml' in w for w in r.warnings)
    b.repair(bag)
    with b.open_reader(bag) as r:
        assert r.warnings == [] and r.message_count == 8 and r.version == b.METADATA_VERSION
        assert all(t.type_hash.startswith('RIHS01_') for t in r.topics.values())


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_threaded_writer_takes_writes_from_any_thread(tmp_path, storage):
    """
    sqlite3 objects refuse use from another thread.

    The threaded writer owns its BagWriter in one.
    """
    import threading

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    out = tmp_path / 'threads'
    w = b.ThreadedBagWriter(out, storage=storage)
    w.add_topic('/x', 'std_msgs/msg/Float64')

    def burst(k):
        for i in range(50):
            w.write_raw(
                '/x',
                1_000_000_000 * (k + 1) + i,
                serialize_message(Float64(data=float(k * 100 + i))),
            )

    threads = [threading.Thread(target=burst, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    w.close()
    with b.open_reader(out) as r:
        assert r.topics['/x'].count == 150
    with pytest.raises(
        b.BagError, match='exists'
    ):  # the writer's errors reach the caller's thread
        b.ThreadedBagWriter(out, storage=storage)
    w = b.ThreadedBagWriter(tmp_path / 'bad', storage=storage)
    w.write_raw('/not_added', 1, b'\x00')
    with pytest.raises(b.BagError, match='/not_added'):
        w.close()
    with pytest.raises(
        b.BagError, match='/not_added'
    ):  # the error stays, and nothing waits forever
        w.add_topic('/y', 'std_msgs/msg/Float64')
    w = b.ThreadedBagWriter(tmp_path / 'closed', storage=storage)
    w.close()
    with pytest.raises(b.BagError, match='closed'):
        w.add_topic('/y', 'std_msgs/msg/Float64')
    with pytest.raises(b.BagError, match='closed'):
        w.write_raw('/y', 1, b'\x00')


@pytest.mark.parametrize('storage', STORAGES)
def test_silpose_repair_truncated_storage_on_a_copy(tmp_path, storage, capsys, monkeypatch):
    """`silpose repair` keeps what can be read of a cut-off bag, in a copy; the original stays."""
    from silpose_ros.bag import repair_command

    # frames big enough for several MCAP chunks: a cut costs the chunk it falls in, not the file
    bag = write_camera_bag(tmp_path / 'bag', _frames(n=12, w=320, h=240), storage=storage)
    f = b.bag_files(bag)[0]
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * 0.6)])
    cut = f.read_bytes()
    with pytest.raises(b.BagError, match=f'try: silpose repair {bag} '):  # the advice followed
        b.open_reader(bag)
    rc = repair_command.main([str(bag), '--json', str(tmp_path / 'r.json')])
    out = capsys.readouterr()
    assert f.read_bytes() == cut  # the damaged original is left as it was
    fixed = tmp_path / 'bag.repaired'
    assert rc == 0, out.err
    report = json.loads((tmp_path / 'r.json').read_text())
    with b.open_reader(fixed) as r:
        assert r.warnings == [] and 0 < r.message_count == report['message_count'] < 48
        assert all(fr.error is None for fr in r.images())
    assert f'holds {report["message_count"]} messages' in out.out
    assert repair_command.main([str(bag)]) == 1  # the copy exists: not overwritten
    assert 'exists already' in capsys.readouterr().err
    monkeypatch.chdir(bag)  # run in the bag's folder: the copy goes beside it
    assert repair_command.main(['.', '-o', str(tmp_path / 'again')]) == 0
    fixed.rename(tmp_path / 'first')
    assert repair_command.main(['.']) == 0 and fixed.is_dir()


def test_silpose_repair_names_the_input_not_its_copy(tmp_path, capsys):
    """A refusal names the user's bag; a folder with no storage file is not copied first."""
    from silpose_ros.bag import repair_command

    empty = tmp_path / 'empty'
    empty.mkdir()
    assert repair_command.main([str(empty), '-o', str(tmp_path / 'copy')]) == 1
    err = capsys.readouterr().err
    assert f'{empty}: no .db3 or .mcap storage files' in err and 'copy' not in err
    assert not (tmp_path / 'copy').exists()
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'x.db3').write_bytes(bytes(range(256)) * 20)
    assert repair_command.main([str(junk), '-o', str(tmp_path / 'copy')]) == 1
    err = capsys.readouterr().err
    assert f'{junk / "x.db3"}: damaged' in err and 'copy' not in err, err
    assert not (tmp_path / 'copy').exists()


def test_split_mcap_bag_is_repaired_as_a_whole(tmp_path, capsys):
    """A cut file of a split bag gets the advice to repair the bag, not to move it out of it."""
    from ruamel.yaml import YAML
    from silpose_ros.bag import repair_command

    split = tmp_path / 'split'
    split.mkdir()
    yaml = YAML(typ='safe')
    files = []
    for i in range(2):
        part = write_camera_bag(tmp_path / f'p{i}', _frames(n=6, w=160, h=120), storage='mcap')
        b.bag_files(part)[0].rename(split / f'a_{i}.mcap')
        info = yaml.load(part / 'metadata.yaml')
        about = info['rosbag2_bagfile_information']
        files += [dict(f, path=f'a_{i}.mcap') for f in about['files']]
    about.update(relative_file_paths=['a_0.mcap', 'a_1.mcap'], files=files)
    yaml.dump(info, split / 'metadata.yaml')
    cut = split / 'a_0.mcap'
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size * 6 // 10])
    with pytest.raises(b.BagError) as err:
        b.open_reader(split)
    why = str(err.value)
    assert f'try: silpose repair {split} ' in why and 'folder of its own' not in why, why
    assert why.count('silpose repair') == 1, why
    with pytest.raises(b.BagError, match=f'try: silpose repair {split} '):
        b.open_reader(cut)  # a split file given alone: its folder is still the bag
    assert repair_command.main([str(split)]) == 0, capsys.readouterr().err
    assert (tmp_path / 'split.repaired' / 'a_1.mcap').is_file()


def test_silpose_repair_dot_dot_writes_beside_the_bag(tmp_path, capsys, monkeypatch):
    """`silpose repair ..` from a folder inside the bag copies it beside the bag, not into it."""
    from silpose_ros.bag import repair_command

    bag = write_camera_bag(tmp_path / 'bag', _frames(n=12, w=320, h=240), storage='mcap')
    f = b.bag_files(bag)[0]
    f.write_bytes(f.read_bytes()[: f.stat().st_size * 6 // 10])
    (bag / 'notes').mkdir()
    monkeypatch.chdir(bag / 'notes')
    fixed = tmp_path / 'bag.repaired'
    with pytest.raises(b.BagError, match=f'to {fixed}\\)'):
        b.open_reader('..')
    assert repair_command.main(['..']) == 0, capsys.readouterr().err
    assert fixed.is_dir() and sorted(p.name for p in (bag / 'notes').iterdir()) == []
