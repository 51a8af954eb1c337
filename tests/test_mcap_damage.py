"""Damage in an MCAP file is counted, reported by inspect, warned by every command, and refused
with --strict (issue 11). Before, a removed or zeroed chunk or a corrupt record length inside a
CRC-valid chunk exited 0 with only "dropped frames" and ``truncated: no``.

The mutants are made from a bundled sample by editing its bytes with mcap's own record classes;
the expected losses are counted independently from the unmodified file (mcap's StreamReader).
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from retarget_cli import cli
from retarget_cli.logs.reader import read_session

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "herb_unnatural.mcap"
SKELETON_CHANNEL = 1  # /skeleton in the sample (one whole-frame message per frame)


def _chunks(data: bytes) -> list[tuple[int, int, Chunk]]:
    """(start, end, chunk) of every chunk record, by walking the top-level records."""
    out, position = [], 8
    while position < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, position)
        end = position + 9 + length
        if opcode == 0x06:
            record = next(iter(StreamReader(__import__("io").BytesIO(data[position:end]), skip_magic=True,
                                            emit_chunks=True).records))
            out.append((position, end, record))
        if opcode == 0x02:
            break
        position = end
    return out


def _skeleton_messages(chunk: Chunk) -> int:
    return sum(1 for r in breakup_chunk(chunk) if isinstance(r, Message) and r.channel_id == SKELETON_CHANNEL)


def _chunk_bytes(chunk: Chunk) -> bytes:
    builder = RecordBuilder()
    chunk.write(builder)
    return builder.end()


@pytest.fixture(scope="module")
def sample() -> tuple[bytes, list[tuple[int, int, Chunk]]]:
    data = SAMPLE.read_bytes()
    return data, _chunks(data)


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_the_intact_sample_has_no_damage():
    assert read_session(SAMPLE).damage is None


def test_zeroed_chunk_is_counted(sample, tmp_path):
    data, chunks = sample
    start, end, chunk = chunks[5]
    path = _write(tmp_path, "zeroed.mcap", data[:start] + bytes(end - start) + data[end:])
    session = read_session(path)
    assert session.damage is not None and session.damage.chunks == 1
    assert session.damage.frames_lost == _skeleton_messages(chunk)
    assert session.frame_count == 3641 - _skeleton_messages(chunk)


def test_removed_chunk_is_counted_from_the_statistics(sample, tmp_path):
    data, chunks = sample
    start, end, chunk = chunks[7]
    path = _write(tmp_path, "removed.mcap", data[:start] + data[end:])
    damage = read_session(path).damage
    assert damage is not None and damage.chunks == 1 and damage.frames_lost == _skeleton_messages(chunk)
    assert damage.messages_lost == len([r for r in breakup_chunk(chunk) if isinstance(r, Message)])


def test_corrupt_record_length_inside_a_crc_valid_chunk_is_counted(sample, tmp_path):
    data, chunks = sample
    start, end, chunk = chunks[3]
    inner = bytearray(zstandard.decompress(chunk.data, chunk.uncompressed_size))
    # the 4th record inside the chunk: make its length run past the chunk's end
    offset = 0
    for _ in range(3):
        offset += 9 + struct.unpack_from("<Q", inner, offset + 1)[0]
    struct.pack_into("<Q", inner, offset + 1, 10 * len(inner))
    kept = sum(1 for r in breakup_chunk(Chunk(compression="", data=bytes(inner[:offset]), message_end_time=0,
                                              message_start_time=0, uncompressed_crc=0, uncompressed_size=offset))
               if isinstance(r, Message) and r.channel_id == SKELETON_CHANNEL)
    damaged = Chunk(compression="zstd", data=zstandard.compress(bytes(inner)), message_end_time=chunk.message_end_time,
                    message_start_time=chunk.message_start_time, uncompressed_crc=zlib.crc32(bytes(inner)),
                    uncompressed_size=len(inner))
    path = _write(tmp_path, "length.mcap", data[:start] + _chunk_bytes(damaged) + data[end:])
    damage = read_session(path).damage
    assert damage is not None and damage.chunks == 1
    assert damage.frames_lost == _skeleton_messages(chunk) - kept


def test_chunk_failing_its_crc_is_counted(sample, tmp_path):
    data, chunks = sample
    start, end, chunk = chunks[2]
    bad = Chunk(compression=chunk.compression, data=chunk.data, message_end_time=chunk.message_end_time,
                message_start_time=chunk.message_start_time, uncompressed_crc=chunk.uncompressed_crc ^ 1,
                uncompressed_size=chunk.uncompressed_size)
    path = _write(tmp_path, "crc.mcap", data[:start] + _chunk_bytes(bad) + data[end:])
    damage = read_session(path).damage
    assert damage.chunks == 1 and damage.frames_lost == _skeleton_messages(chunk)
    assert any("CRC" in d for d in damage.details)


def _cli(monkeypatch, capsys, *args):
    try:
        cli.main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_inspect_reports_damage_and_strict_refuses_it(sample, tmp_path, monkeypatch, capsys):
    data, chunks = sample
    start, end, chunk = chunks[5]
    path = _write(tmp_path, "zeroed.mcap", data[:start] + bytes(end - start) + data[end:])
    lost = _skeleton_messages(chunk)
    code, out, err = _cli(monkeypatch, capsys, "inspect", path, "--json")
    report = json.loads(out)
    assert code == 0 and report["damage"]["chunks"] == 1 and report["damage"]["frames_lost"] == lost
    assert f"damaged: 1 chunks, {lost} frames lost" in err
    code, out, err = _cli(monkeypatch, capsys, "inspect", path)
    assert code == 0 and "damaged" in out
    code, out, err = _cli(monkeypatch, capsys, "inspect", path, "--strict")
    assert code == 2 and err.count("\n") == 1 and f"damaged: 1 chunks, {lost} frames lost" in err


@pytest.mark.parametrize("command", [["train", "--out", "{tmp}/m.yaml"], ["audit"]])
def test_every_command_warns_and_strict_exits_2(sample, tmp_path, monkeypatch, capsys, command):
    data, chunks = sample
    start, end, _ = chunks[30]
    path = _write(tmp_path, "zeroed.mcap", data[:start] + bytes(end - start) + data[end:])
    args = [a.format(tmp=tmp_path) for a in command]
    code, out, err = _cli(monkeypatch, capsys, args[0], path, *args[1:], "--strict")
    assert code == 2 and err.count("\n") == 1 and "damaged: 1 chunks" in err and "--strict" in err
    assert not (tmp_path / "m.yaml").exists()
    code, out, err = _cli(monkeypatch, capsys, args[0], path, *args[1:])
    assert code == 0 and "damaged: 1 chunks" in err


def test_chunk_with_a_damaged_opcode_is_counted_missing(sample, tmp_path):
    # an unknown opcode is skipped, as the MCAP spec asks; the file's statistics then miss a chunk
    data, chunks = sample
    start, end, chunk = chunks[9]
    path = _write(tmp_path, "opcode.mcap", data[:start] + b"\x80" + data[start + 1:])
    damage = read_session(path).damage
    assert damage is not None and damage.chunks == 1 and damage.frames_lost == _skeleton_messages(chunk)


def test_frames_lost_from_a_per_joint_log_are_estimated_in_frames_not_messages(tmp_path):
    """openni_tracker publishes one transform per joint (15 messages per frame, robot tf between):
    a removed chunk's lost messages become frames by the stream's frames per message. The test
    counts the tracker frames whose joint messages were in that chunk, from the chunk itself."""
    from mcap.writer import Writer
    from test_logs_realistic import openni_stream, skeleton_of, truth

    messages, firsts = openni_stream(skeleton_of(truth(240)), seed=3)
    path = tmp_path / "per_joint.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle, chunk_size=64 * 1024)
        writer.start()
        channel = writer.register_channel("/tf", "json", writer.register_schema("foxglove.FrameTransform", "jsonschema", b"{}"))
        for t, transforms in messages:
            for parent, child, xyz in transforms:
                data = {"timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "parent_frame_id": parent,
                        "child_frame_id": child, "translation": dict(zip("xyz", map(float, xyz))),
                        "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}
                writer.add_message(channel, log_time=t, publish_time=t, data=json.dumps(data).encode())
        writer.finish()
    data = path.read_bytes()
    chunks = _chunks(data)
    assert len(chunks) >= 4
    start, end, chunk = chunks[len(chunks) // 2]
    damaged = _write(tmp_path, "removed.mcap", data[:start] + data[end:])
    removed = [r for r in breakup_chunk(chunk) if isinstance(r, Message)]
    joint_times = [r.log_time for r in removed if b"openni_depth_frame" in r.data]
    frames_hit = np.unique(np.searchsorted(firsts, joint_times, side="right") - 1)
    damage = read_session(damaged).damage
    assert damage is not None and damage.messages_lost == len(removed)
    assert abs(damage.frames_lost - frames_hit.size) <= 2  # an estimate: frames cut at the chunk's edges
    assert damage.frames_lost < len(removed) / 5  # frames, not messages
