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
Repairing a rosbag2 directory whose writer was killed.

sqlite3 rolls back or folds in its journal, an MCAP file without footer is rewritten with every
complete message, and metadata.yaml is rebuilt from the storage.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import sqlite3

from rosbags.rosbag2 import Reader as _Reader
from rosbags.rosbag2.metadata import parse_qos
from silpose_ros.bag.errors import BagError
from silpose_ros.bag.messages import type_hash
from silpose_ros.bag.metadata import (
    bag_files,
    build_metadata,
    load_metadata,
    STORAGE_SUFFIX,
    write_metadata,
)
from silpose_ros.bag.reader import check_mcap_complete
from silpose_ros.bag.space import RESERVE_NAME


def _salvage_mcap(src: Path) -> dict:
    """
    Rewrite ``src`` in place with every complete record before the first damaged one.

    (plus a proper index, summary and footer). Returns what was kept.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapFileWriter

    tmp = src.with_name(src.name + '.repair.tmp')
    kept = 0
    error = None
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    with src.open('rb') as fin, tmp.open('wb') as fout:
        w = McapFileWriter(fout, compression=CompressionType.NONE)
        w.start(profile='ros2', library='silpose_ros bag.repair')
        try:
            for rec in StreamReader(fin, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    if rec.id not in schema_map:
                        schema_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    if rec.id not in channel_map:
                        channel_map[rec.id] = w.register_channel(
                            rec.topic,
                            rec.message_encoding,
                            schema_map.get(rec.schema_id, 0),
                            dict(rec.metadata),
                        )
                elif isinstance(rec, Message):
                    if rec.channel_id in channel_map:
                        w.add_message(
                            channel_map[rec.channel_id],
                            rec.log_time,
                            rec.data,
                            rec.publish_time,
                            rec.sequence,
                        )
                        kept += 1
        except (McapError, EOFError, ValueError, OSError, RuntimeError, IndexError) as err:
            error = f'{type(err).__name__}: {err}'
        # a half-written chunk can fail in any decompressor
        except Exception as err:  # noqa: BLE001
            error = f'{type(err).__name__}: {err}'
        w.finish()
    os.replace(tmp, src)
    return {'file': src.name, 'messages_kept': kept, 'stopped_at': error}


def _settle_sqlite(db: Path) -> dict:
    """
    Let sqlite roll back an unfinished transaction / fold a WAL in.

    Then switch to the DELETE journal.
    """
    try:
        con = sqlite3.connect(str(db))
        try:
            con.execute('PRAGMA wal_checkpoint(TRUNCATE)')
            con.execute('PRAGMA journal_mode=DELETE')
            check = con.execute('PRAGMA quick_check').fetchone()[0]
            has_tables = con.execute(
                "SELECT count(*) FROM sqlite_master WHERE type='table' AND "
                "name IN ('messages','topics')"
            ).fetchone()[0]
        finally:
            con.close()
    except sqlite3.DatabaseError as err:
        # past what a rollback mends (a cut-off or overwritten file): keep what can be read
        return _salvage_sqlite(db, str(err))
    except sqlite3.Error as err:
        raise BagError(f'{db}: sqlite cannot open or recover the database ({err})') from err
    if has_tables != 2:
        raise BagError(f'{db}: not a rosbag2 database (no topics/messages tables)')
    if check != 'ok':
        return _salvage_sqlite(db, check)
    return {'file': db.name, 'integrity': check}


def _readable_rows(con, table: str, lo: int, hi: int, out: list) -> int:
    """Append the rows of ``table`` with rowid in [lo, hi] that sqlite can read; count the rest."""
    query = f'SELECT * FROM {table} WHERE rowid BETWEEN ? AND ?'
    try:
        # all or nothing: a range that fails half-way is read again in halves
        rows = con.execute(query, (lo, hi)).fetchall()
    except sqlite3.DatabaseError:
        if lo == hi:
            return 1
        mid = (lo + hi) // 2
        return _readable_rows(con, table, lo, mid, out) + _readable_rows(
            con, table, mid + 1, hi, out
        )
    out.extend(rows)
    return 0


def _salvage_sqlite(db: Path, check: str) -> dict:
    """
    Copy every row sqlite can still read into a new database, which replaces ``db``.

    Python's sqlite3 has no ``.recover``; this reads each table by rowid ranges and halves a range
    that fails until single rows, so one damaged page costs only the rows on it. What cannot be
    read is counted, not guessed.
    """
    tmp = db.with_name(db.name + '.salvage.tmp')
    tmp.unlink(missing_ok=True)
    # A cut-off file is shorter than its header says, and sqlite then refuses every query: a copy
    # padded with empty pages to the stated size reads, the missing pages failing alone.
    padded = db.with_name(db.name + '.padded.tmp')
    shutil.copyfile(db, padded)
    header = padded.read_bytes()[:100]
    if len(header) == 100 and header.startswith(b'SQLite format 3\0'):
        page = int.from_bytes(header[16:18], 'big')
        page = 65536 if page == 1 else page
        want = page * int.from_bytes(header[28:32], 'big')
        have = padded.stat().st_size
        if want > have:
            with padded.open('ab') as fh:
                fh.write(b'\0' * (want - have))
    src = sqlite3.connect(f'file:{padded}?mode=ro', uri=True)
    dst = sqlite3.connect(str(tmp))
    kept, lost = {}, {}
    try:
        tables = src.execute(
            "SELECT name, sql FROM sqlite_master WHERE type='table' AND sql IS NOT NULL"
        ).fetchall()
        if not {'messages', 'topics'} <= {name for name, _ in tables}:
            raise BagError(f'{db}: not a rosbag2 database (no topics/messages tables)')
        for name, sql in tables:
            dst.execute(sql)
            try:
                lo, hi = src.execute(f'SELECT min(rowid), max(rowid) FROM {name}').fetchone()
            except sqlite3.DatabaseError:
                lo = hi = None
            rows: list = []
            lost[name] = 0 if lo is None else _readable_rows(src, name, lo, hi, rows)
            if rows:
                marks = ','.join('?' * len(rows[0]))
                dst.executemany(f'INSERT INTO {name} VALUES ({marks})', rows)
            kept[name] = len(rows)
        for (sql,) in src.execute(
            "SELECT sql FROM sqlite_master WHERE type='index' AND sql IS NOT NULL"
        ).fetchall():
            dst.execute(sql)
        dst.commit()
    except (sqlite3.DatabaseError, BagError) as err:
        dst.close()
        tmp.unlink(missing_ok=True)
        if isinstance(err, BagError):
            raise
        raise BagError(f'{db}: damaged beyond what can be read ({check}; {err})') from err
    finally:
        src.close()
        padded.unlink(missing_ok=True)
    dst.close()
    if not kept.get('messages'):
        tmp.unlink(missing_ok=True)
        raise BagError(f'{db}: no message could be read back ({check})')
    os.replace(tmp, db)
    return {
        'file': db.name,
        'integrity': check,
        'rows_kept': kept,
        'rows_lost': {k: v for k, v in lost.items() if v},
    }


def repair(path: str | os.PathLike) -> dict:
    """
    Make an interrupted rosbag2 directory readable again, in place.

    sqlite3: sqlite rolls back the unfinished transaction (or folds in the WAL); everything
    committed stays. MCAP: the file is rewritten with every complete message before the damage,
    then indexed and closed. Then metadata.yaml is rebuilt from what the storage files really hold
    (keeping type hashes from the old metadata.yaml where the storage has none). Returns a report
    dict.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f'repair needs a rosbag2 directory, got {bag}')
    files = bag_files(bag)
    if not files:
        raise BagError(f'{bag}: no .db3 or .mcap storage files to repair')
    kinds = {STORAGE_SUFFIX[f.suffix] for f in files}
    if len(kinds) != 1:
        raise BagError(f'{bag}: mixed storage files ({", ".join(f.name for f in files)})')
    storage = kinds.pop()
    (bag / RESERVE_NAME).unlink(missing_ok=True)  # the space a killed writer held back
    old_hashes, old_qos = {}, {}
    if (bag / 'metadata.yaml').exists():
        try:
            info = load_metadata(bag)['rosbag2_bagfile_information']
            for t in info.get('topics_with_message_count', []):
                md = t['topic_metadata']
                old_hashes[md['name']] = md.get('type_description_hash', '')
                old_qos[md['name']] = md.get('offered_qos_profiles', '')
        except (BagError, KeyError, TypeError):
            pass
    report = {'path': str(bag), 'storage': storage, 'files': []}
    for f in files:
        if storage == 'sqlite3':
            report['files'].append(_settle_sqlite(f))
        else:
            try:
                check_mcap_complete(f)
                with _Reader(f):
                    pass
                report['files'].append({'file': f.name, 'messages_kept': None, 'stopped_at': None})
            except Exception:  # noqa: BLE001
                report['files'].append(_salvage_mcap(f))
    topics: dict[str, list] = {}
    file_infos = []
    for f in files:
        try:
            with _Reader(f) as r:
                n = r.message_count
                start = r.start_time if n else 0
                dur = (r.end_time - 1 - r.start_time) if n else 0
                file_infos.append((f.name, start, dur, n))
                for c in r.connections:
                    t = topics.setdefault(
                        c.topic,
                        [
                            c.topic,
                            c.msgtype,
                            0,
                            c.digest or old_hashes.get(c.topic, ''),
                            c.ext.offered_qos_profiles or parse_qos(old_qos.get(c.topic, '')),
                        ],
                    )
                    t[2] += c.msgcount
        except Exception as err:  # noqa: BLE001
            raise BagError(f'{f}: still unreadable after repair ({err})') from err
    counted = [fi for fi in file_infos if fi[3]]
    start = min((fi[1] for fi in counted), default=0)
    end = max((fi[1] + fi[2] for fi in counted), default=0)
    for t in topics.values():
        if not t[3]:
            t[3] = type_hash(t[1])
    meta = build_metadata(
        storage,
        [f.name for f in files],
        [tuple(t) for t in topics.values()],
        start,
        end - start,
        file_infos,
    )
    write_metadata(bag, meta)
    report['message_count'] = sum(fi[3] for fi in file_infos)
    report['topics'] = {t[0]: t[2] for t in topics.values()}
    return report
