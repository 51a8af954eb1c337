"""ROS 1 ``.bag`` and rosbag2 (``.db3`` file or bag folder) sessions, through rosbags.

A bag's connections become channels as MCAP stores the same data (a ``.bag`` message is
``ros1``-encoded with its ``ros1msg`` definition; a rosbag2 message is ``cdr`` with its ``ros2msg``
definition), and its messages are fed, in the bag's time order, to the one reading pass that MCAP
logs go through (``reader._Scan``): same topic discovery, names (openni ``<joint>_<user>``), frame
grouping, users, examples and errors. A message's log time is the bag's record time (receive
time, nanoseconds), as for MCAP ``log_time``. rosbag2 connections without a stored definition
(older bags) take the definition of their type from rosbags' bundled ROS 2 types.

Every message a container holds is read, and what it says it holds is checked (``mcap_records.Damage``,
the same record MCAP damage goes to, so ``inspect``'s ``damaged:`` line, the one warning and ``--strict``
treat every container alike):

- a rosbag2 folder: ``metadata.yaml`` is read here (bounded YAML), and each storage file listed is read
  whole: SQLite files through rosbags' storage reader with every topic the database defines, MCAP files
  through this project's MCAP pass (``mcap_records``: chunk damage counted). Connections are matched by
  topic and type only, never by their QoS text: ``metadata.yaml`` and the database spell the QoS profiles
  differently in rosbag2's own test bags (rosbags' folder reader, which matches that text, reads none of
  their messages). Per topic, the messages read are compared with ``metadata.yaml``'s
  ``message_count``: fewer are messages lost, more a disagreement; a listed file that is missing loses
  its messages the same way;
- a ``.db3`` (alone or in a folder): messages whose ``topic_id`` names no row of ``topics`` (which a
  join drops in silence) are counted lost;
- a ROS 1 bag: a chunk that cannot be decompressed or whose records are not what its index says is
  damaged (counted; the other chunks are read); the messages its index (chunk info records) lists per
  connection are compared with those read; index entries of a connection the bag does not define are
  counted lost.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from mcap.records import Channel, Schema

from ..errors import RetargetError, clipped
from . import ros1
from .mcap_records import Damage

_METADATA = "metadata.yaml"
_NO_CHANNEL = -1  # ``Damage.messages_lost`` key of messages that name no channel (a topic id or connection undefined)


def scan_bag(path: Path, kind: str, scan) -> int:
    """Feed the bag at ``path`` (``kind`` ``bag`` or ``rosbag2``) into ``scan``; returns its size in bytes."""
    size = sum(p.stat().st_size for p in path.iterdir() if p.is_file()) if path.is_dir() else path.stat().st_size
    if kind == "bag":
        _scan_ros1(path, scan)
    elif path.is_dir():
        _scan_folder(path, scan)
    else:
        _scan_db3(path, scan, None, scan.damage)
    return size


def _fail(path: Path, what: str, exc: Exception, opening: bool) -> RetargetError:
    doing = f"cannot open as a {what}" if opening else f"damaged {what}"
    return RetargetError(f"{path}: {doing} ({type(exc).__name__}: {clipped(str(exc))})")


# ----------------------------------------------------------------------------- ROS 1


def _scan_ros1(path: Path, scan) -> None:
    from rosbags.rosbag1 import Reader

    what = "ROS 1 bag"
    try:
        reader = Reader(path)
        reader.open()
    except RetargetError:
        raise
    except Exception as exc:  # rosbags' ReaderError, decompression errors on damaged bags
        raise _fail(path, what, exc, True) from None
    try:
        topics = {}
        for connection in reader.connections:
            text = getattr(connection.msgdef, "data", "") or ""
            scan.add_channel(*_channel(connection.id, connection.topic, connection.msgtype, text,
                                       ros1.MESSAGE_ENCODING, ros1.SCHEMA_ENCODING))
            topics[connection.id] = connection.topic
        feed = scan.feed
        for connection_id, timestamp, data in _ros1_messages(reader, scan.damage):
            feed(connection_id, timestamp, data)
        indexed: dict[int, int] = {}
        for info in reader.chunk_infos:
            for connection_id, count in info.connection_counts.items():
                indexed[connection_id] = indexed.get(connection_id, 0) + count
    except RetargetError:
        raise
    except Exception as exc:
        raise _fail(path, what, exc, False) from None
    finally:
        reader.close()
    damage = scan.damage
    damage.counted = True
    for connection_id, count in sorted(indexed.items()):
        if connection_id not in topics:
            damage.lose(_NO_CHANNEL, count, f"{count} messages the bag's index lists name connection "
                                                    f"{connection_id}, which the bag does not define")
            continue
        _compare(damage, connection_id, topics[connection_id], count, scan.counts.get(connection_id, 0), "the bag's index")


def _ros1_messages(reader, damage: Damage):
    """``(connection id, log time, data)`` of a ROS 1 bag in time order, as rosbags' ``Reader.messages``
    reads them (its index entries merged by time, each record read at its chunk offset), except that a
    chunk that cannot be decompressed, or a record that is not the message its index entry names, is
    damage (counted, the rest read) rather than the end of the reading. Messages lost that way are then
    counted against the bag's index (``_compare``)."""
    import heapq
    import os
    from io import BytesIO

    from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

    known = {c.id for c in reader.connections}
    bad: set[int] = set()  # chunks found damaged
    current: tuple[int, BytesIO | None] = (-1, None)
    for entry in heapq.merge(*(reader.indexes[c.id] for c in reader.connections)):
        if entry.chunk_pos in bad:
            continue
        try:
            if current[0] != entry.chunk_pos:
                chunk = reader.chunks[entry.chunk_pos]
                reader.bio.seek(chunk.datapos)
                current = (entry.chunk_pos, BytesIO(chunk.decompressor(read_bytes(reader.bio, chunk.datasize))))
            data = current[1]
            data.seek(entry.offset)
            while True:
                header = Header.read(data)
                op = header.get_uint8("op")
                if op != RecordType.CONNECTION:
                    break
                data.seek(read_uint32(data), os.SEEK_CUR)
            if op != RecordType.MSGDATA or header.get_time("time") != entry.time:
                raise ValueError("the record at its index entry is not that message")
            message = read_bytes(data, read_uint32(data))
            connection_id = header.get_uint32("conn")
            if connection_id not in known:
                raise ValueError(f"a message names connection {connection_id}, which the bag does not define")
        except Exception as exc:  # decompression errors, ReaderError, struct errors in a damaged chunk
            bad.add(entry.chunk_pos)
            damage.chunks += 1
            damage.note(entry.chunk_pos, f"a chunk cannot be read ({type(exc).__name__}: {clipped(str(exc), 120)})")
            current = (-1, None)
            continue
        yield connection_id, entry.time, message


def _compare(damage: Damage, key: int, topic: str, stated: int, read: int, source: str) -> int:
    """Messages read on ``topic`` against what ``source`` states: fewer are lost (returned), more a disagreement."""
    if read < stated:
        damage.lose(key, stated - read, f"{stated - read} of the {stated} messages {source} lists on topic "
                                        f"{clipped(topic, 80)} were not found")
        return stated - read
    if read > stated:
        damage.disagreements += 1
        damage.note(-1, f"topic {clipped(topic, 80)} holds {read} messages, {source} lists {stated}")
    return 0


# ----------------------------------------------------------------------------- rosbag2


def _channel(channel_id: int, topic: str, msgtype: str, text: str, message_encoding: str,
             schema_encoding: str) -> tuple[Channel, Schema]:
    schema = Schema(id=channel_id, name=msgtype, encoding=schema_encoding, data=text.encode())
    channel = Channel(id=channel_id, schema_id=channel_id, topic=topic, message_encoding=message_encoding, metadata={})
    return channel, schema


def _bundled_msgdef(msgtype: str) -> str:
    from rosbags.typesys import Stores, get_typestore

    try:
        return get_typestore(Stores.LATEST).generate_msgdef(msgtype, ros_version=2)[0]
    except Exception:  # a type rosbags does not bundle: no definition (its decoder says so if used)
        return ""


def _scan_db3(path: Path, scan, ids: dict[tuple[str, str], int] | None, damage: Damage,
              decompress: Any = None) -> None:
    """Every message of the SQLite file ``path``; ``ids``: the folder's channel id per (topic, type),
    extended with topics only the database defines (None: the database's own topic ids)."""
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    what = "rosbag2 database"
    try:
        storage = Sqlite3Reader(path)
        storage.open()
    except Exception as exc:  # ReaderError, apsw errors
        raise _fail(path, what, exc, True) from None
    try:
        own: dict[int, int] = {}  # the database's topic id -> channel id
        for connection in storage.connections:
            key = (connection.topic, connection.msgtype)
            channel_id = connection.id if ids is None else ids.setdefault(key, len(ids) + 1)
            own[connection.id] = channel_id
            text = getattr(connection.msgdef, "data", "") or _bundled_msgdef(connection.msgtype)
            encoding = getattr(connection.ext, "serialization_format", "cdr") or "cdr"
            scan.add_channel(*_channel(channel_id, connection.topic, connection.msgtype, text, encoding, "ros2msg"))
        feed = scan.feed
        if storage.connections:
            for connection, timestamp, data in storage.messages(storage.connections):
                feed(own[connection.id], timestamp, data if decompress is None else decompress(data))
        orphans = storage.dbconn.execute(
            "SELECT topic_id, count(*) FROM messages WHERE topic_id NOT IN (SELECT id FROM topics) GROUP BY topic_id"
        ).fetchall()
    except RetargetError:
        raise
    except Exception as exc:
        raise _fail(path, what, exc, False) from None
    finally:
        storage.close()
    damage.counted = True
    for topic_id, count in orphans:
        damage.lose(_NO_CHANNEL, int(count),
                    f"{count} messages in {path.name} name topic id {clipped(repr(topic_id), 40)}, "
                    "which its topics table does not define")


def _scan_folder(folder: Path, scan) -> None:
    """A rosbag2 folder: every storage file ``metadata.yaml`` lists, counts checked per topic."""
    info = _read_metadata(folder)
    ids: dict[tuple[str, str], int] = {}
    for name, msgtype, _, _ in info["topics"]:
        ids.setdefault((name, msgtype), len(ids) + 1)
    damage = scan.damage
    damage.counted = True
    storage, mode = info["storage"], info["compression_mode"]
    decompress = _zstd_message if mode == "message" else None
    with tempfile.TemporaryDirectory(prefix="retarget-rosbag2-") as scratch:
        for listed in info["files"]:
            path = folder / Path(listed).name
            if not path.is_file():
                damage.regions += 1
                damage.note(-1, f"{clipped(listed, 80)}, listed in {_METADATA}, is missing")
                continue
            if mode == "file":
                path = _zstd_file(path, Path(scratch))
            kind = storage or ("mcap" if path.suffix.lower() == ".mcap" else "sqlite3")
            if kind == "mcap":
                _scan_mcap_file(path, scan, ids)
            elif kind == "sqlite3":
                _scan_db3(path, scan, ids, damage, decompress)
            else:
                raise RetargetError(f"{folder / _METADATA}: storage_identifier {clipped(repr(kind), 60)} is not read "
                                    "(sqlite3 or mcap)")
    read: dict[str, int] = {}
    for channel_id, channel in scan.channels.items():
        read[channel.topic] = read.get(channel.topic, 0) + scan.counts.get(channel_id, 0)
    stated: dict[str, int] = {}
    for name, _, _, count in info["topics"]:
        stated[name] = stated.get(name, 0) + count
    keys: dict[str, list[int]] = {}
    for channel in scan.channels.values():
        keys.setdefault(channel.topic, []).append(channel.id)
    # Messages naming an undefined topic id are some listed topic's shortfall: counted once, on that topic.
    orphans = damage.messages_lost.pop(_NO_CHANNEL, 0)
    shortfall = 0
    for topic in sorted(set(read) | set(stated)):
        channels = keys.get(topic, [_NO_CHANNEL])
        known = sum(damage.messages_lost.get(c, 0) for c in keys.get(topic, ()))  # already counted (MCAP damage)
        shortfall += _compare(damage, channels[0], topic, stated.get(topic, 0) - known, read.get(topic, 0), _METADATA)
    if orphans > shortfall:
        damage.messages_lost[_NO_CHANNEL] = damage.messages_lost.get(_NO_CHANNEL, 0) + orphans - shortfall


def _scan_mcap_file(path: Path, scan, ids: dict[tuple[str, str], int]) -> None:
    """One MCAP storage file through the MCAP record pass (``mcap_records``: its damage counted and added
    to the folder's). Split files number their channels each their own way: channels are renumbered to
    the folder's ids, by topic and schema name."""
    from mcap.records import Message

    from .mcap_records import Truncated, iter_records
    from .reader import _check_file

    size = _check_file(path)
    damage = Damage()
    local_schemas: dict[int, Schema] = {}
    local_ids: dict[int, int] = {}
    feed = scan.feed
    try:
        with open(path, "rb") as handle:
            for record in iter_records(path, handle, size, damage):
                kind = type(record)
                if kind is Message:
                    channel_id = local_ids.get(record.channel_id)
                    if channel_id is not None:  # else: a channel never defined, counted by ``Damage.finish``
                        feed(channel_id, record.log_time, record.data)
                elif kind is Schema:
                    local_schemas[record.id] = record
                elif kind is Channel and record.id not in local_ids:
                    schema = local_schemas.get(record.schema_id)
                    channel_id = ids.setdefault((record.topic, schema.name if schema else ""), len(ids) + 1)
                    local_ids[record.id] = channel_id
                    scan.add_channel(
                        Channel(id=channel_id, schema_id=channel_id, topic=record.topic,
                                message_encoding=record.message_encoding, metadata=record.metadata),
                        None if schema is None else Schema(id=channel_id, name=schema.name, encoding=schema.encoding,
                                                           data=schema.data))
    except Truncated:
        scan.truncated = True
        scan.warnings.append(f"{path}: file is truncated (ends inside a record after {size} bytes, no footer); "
                             "read every complete chunk before the cut")
    finally:
        scan.damage.merge(damage, path.name, local_ids)


def _zstd_message(data: bytes) -> bytes:
    import zstandard

    return zstandard.ZstdDecompressor().decompressobj().decompress(data)


def _zstd_file(path: Path, scratch: Path) -> Path:
    """A file-compressed storage file (``x.db3.zstd``), decompressed into ``scratch``."""
    import shutil

    import zstandard

    target = scratch / path.stem  # x.db3
    try:
        with open(path, "rb") as source, open(target, "wb") as out:
            shutil.copyfileobj(zstandard.ZstdDecompressor().stream_reader(source), out)
    except zstandard.ZstdError as exc:
        raise RetargetError(f"{path}: cannot decompress (zstd: {clipped(str(exc))})") from None
    return target


def _read_metadata(folder: Path) -> dict:
    """The fields of ``metadata.yaml`` the reader uses, checked (one-line errors naming the key)."""
    from ..safe_yaml import CONFIG_LIMITS, load_yaml

    where = folder / _METADATA
    data = load_yaml(where, "rosbag2 metadata", CONFIG_LIMITS)
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise RetargetError(f"{where}: not rosbag2 metadata (no 'rosbag2_bagfile_information' mapping)")
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise RetargetError(f"{where}: 'relative_file_paths' must be a list of file names")
    topics = []
    entries = info.get("topics_with_message_count") or []
    if not isinstance(entries, list):
        raise RetargetError(f"{where}: 'topics_with_message_count' must be a list")
    for k, entry in enumerate(entries):
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        count = entry.get("message_count") if isinstance(entry, dict) else None
        if not isinstance(meta, dict) or not isinstance(meta.get("name"), str) or not isinstance(meta.get("type"), str):
            raise RetargetError(f"{where}: topics_with_message_count[{k}] needs topic_metadata with a name and a type")
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise RetargetError(f"{where}: topics_with_message_count[{k}].message_count must be a count, "
                                f"got {clipped(repr(count), 40)}")
        topics.append((meta["name"], meta["type"], meta.get("serialization_format", "cdr"), count))
    mode = str(info.get("compression_mode") or "").lower()
    mode = "" if mode == "none" else mode
    if mode and str(info.get("compression_format") or "") != "zstd" or mode not in ("", "file", "message"):
        raise RetargetError(f"{where}: compression {clipped(repr(info.get('compression_format')), 40)} "
                            f"({clipped(repr(mode), 40)}) is not read (zstd, per file or per message)")
    storage = info.get("storage_identifier") or ""
    return {"files": files, "topics": topics, "storage": str(storage), "compression_mode": mode}
