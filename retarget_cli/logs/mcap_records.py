"""MCAP records in file order, with damage counted instead of lost in silence.

``iter_records(path, handle, size, damage)`` yields the records of an MCAP file (records inside
chunks are yielded in place of their chunk, as ``mcap.stream_reader.StreamReader`` does) and
fills ``damage`` (a ``Damage``) with what could not be read:

- a chunk whose CRC does not match its decompressed bytes, that cannot be decompressed, whose
  decompressed size is not the one it states, or whose records do not tile it exactly (a record
  length running past the chunk's end, a message shorter than its header, a record kind that
  may not appear in a chunk): the chunk is *damaged*. A chunk failing its CRC is dropped whole;
  otherwise the records before the fault are kept and the rest is lost;
- bytes at the top level that are not a record (a zeroed stretch: opcode 0; a length running
  past the end of a file whose footer is intact): a *damaged region*; reading resumes at the next
  position where a chunk (or, in unchunked files, a message of a known channel) plausibly starts;
- the data section's CRC (``DataEnd``) not matching the bytes read;
- chunks and messages missing altogether (a chunk removed from the file): the file's
  ``Statistics`` record states how many chunks and how many messages per channel it holds, so
  ``Damage.finish`` counts those not read. Messages lost inside damaged chunks are counted from
  the ``MessageIndex`` records that follow each chunk when there is no ``Statistics``.

A file that ends inside a record and has no intact footer is *truncated* (``Truncated`` is raised
after everything before the cut was yielded): that is a recording cut short, reported as such,
not counted as damage. Errors that make the file unreadable as a whole raise ``RetargetError``.
Record parsing uses ``mcap.records`` (``Schema.read``, ``Channel.read``, ``Chunk.read``, ...);
messages inside chunks are unpacked directly (``struct``), the hot path of every read.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex, Metadata,
    MetadataIndex, Schema, Statistics, SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
#: A chunk's stated uncompressed size is trusted only up to this (a damaged size must not allocate GBs).
MAX_CHUNK_BYTES = 1 << 30

_HEAD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_FIXED = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_READERS: dict[int, Any] = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.ATTACHMENT: Attachment.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.STATISTICS: Statistics.read, Opcode.METADATA: Metadata.read,
    Opcode.METADATA_INDEX: MetadataIndex.read, Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.DATA_END: DataEnd.read,
}


class Truncated(Exception):
    """The file ends inside a record (or before the footer)."""


@dataclass
class Damage:
    """What a pass could not read. Counts are of chunks (or top-level damaged regions) and messages.

    ``messages_lost`` per channel id: known from the file's ``Statistics`` (or, without it, from
    the ``MessageIndex`` records of damaged chunks); ``details``: the first few faults, with their
    byte offsets, for the warning.
    """

    chunks: int = 0  # chunk records found damaged
    disagreements: int = 0  # counts read that exceed what the file's statistics (or a bag's index, metadata) state
    counted: bool = False  # a bag's index or metadata.yaml states the counts (as Statistics does for MCAP)
    regions: int = 0  # stretches between records that could not be read (a zeroed chunk is one)
    missing: int = 0  # chunks the file's statistics list that were not found (a removed or zeroed chunk)
    data_crc_mismatch: bool = False
    messages_lost: dict[int, int] = field(default_factory=dict)
    details: list[str] = field(default_factory=list)
    # bookkeeping of the pass
    chunks_seen: int = 0
    channels_seen: set[int] = field(default_factory=set)
    read_per_channel: dict[int, int] = field(default_factory=dict)
    statistics: Statistics | None = None
    _index_lost: dict[int, int] = field(default_factory=dict)
    _after_damaged_chunk: bool = False

    @property
    def damaged_chunks(self) -> int:
        """Chunks damaged or missing: a zeroed chunk is both an unreadable region and a missing chunk, once."""
        return self.chunks + max(self.regions, self.missing)

    @property
    def any(self) -> bool:
        return bool(self.chunks or self.regions or self.missing or self.data_crc_mismatch or self.disagreements
                    or sum(self.messages_lost.values()))

    def note(self, offset: int, text: str) -> None:
        """Keep one of the first few faults: ``byte N: text`` (``offset`` -1: a fault with no position)."""
        if len(self.details) < 5:
            self.details.append(text if offset < 0 else f"byte {offset}: {text}")

    def lose(self, key: int, count: int, text: str) -> None:
        """``count`` messages known lost (``key``: their channel id; a negative key for messages on no
        channel), with ``text`` naming them (the topic, the file) among the details."""
        if count > 0:
            self.messages_lost[key] = self.messages_lost.get(key, 0) + count
            self.note(-1, text)

    def merge(self, other: Damage, where: str, keys: dict[int, int] | None = None) -> None:
        """Add ``other``'s damage (one file of a recording split in several, ``where``) to this; ``keys``
        renumbers its channel ids (a channel it does not map: -1, messages on no known channel)."""
        self.chunks += other.chunks
        self.regions += other.regions
        self.missing += other.missing
        self.disagreements += other.disagreements
        self.data_crc_mismatch |= other.data_crc_mismatch
        self.counted |= other.counted or other.statistics is not None
        for key, count in other.messages_lost.items():
            key = key if keys is None else keys.get(key, -1)
            self.messages_lost[key] = self.messages_lost.get(key, 0) + count
        for text in other.details:
            self.note(-1, f"{where}: {text}")

    def finish(self) -> None:
        """Count chunks and messages the file's own Statistics say exist but were not read."""
        undefined = {c: n for c, n in self.read_per_channel.items() if c not in self.channels_seen}
        if undefined:  # their channel record was lost (damaged, or its opcode changed): unreadable
            for channel, count in undefined.items():
                self._index_lost[channel] = self._index_lost.get(channel, 0) + count
                self.read_per_channel[channel] = 0
            self.regions += 1
            self.details.append(f"{sum(undefined.values())} messages on channel ids never defined ({sorted(undefined)[:5]})")
        stats = self.statistics
        if stats is not None:
            if stats.channel_count > len(self.channels_seen):
                self.regions += 1
                self.details.append(f"{stats.channel_count - len(self.channels_seen)} channel(s) the file's statistics list are missing")
            missing = stats.chunk_count - self.chunks_seen
            if missing > 0:
                self.missing = missing
                self.details.append(f"{missing} chunk(s) the file's statistics list are missing")
            for channel, count in stats.channel_message_counts.items():
                lost = count - self.read_per_channel.get(channel, 0)
                if lost > 0:
                    self.messages_lost[channel] = lost
                elif lost < 0:  # more than the statistics state: the summary or the data is not what was written
                    self.disagreements += 1
                    self.note(-1, f"{-lost} more message(s) on channel {channel} than the file's statistics state ({count})")
        else:
            for channel, lost in self._index_lost.items():
                self.messages_lost[channel] = self.messages_lost.get(channel, 0) + lost
        if stats is not None:  # messages on undefined channels were read but are lost all the same
            for channel in undefined:
                self.messages_lost.setdefault(channel, stats.channel_message_counts.get(channel, undefined[channel]))


def iter_records(path: Path, handle, size: int, damage: Damage) -> Iterator[Any]:
    """Records of the file at ``path`` (open binary ``handle`` of ``size`` bytes); see the module docstring."""
    reader = _Reader(path, handle, size, damage)
    try:
        yield from reader.records()
    finally:  # also when the file turns out truncated
        damage.finish()


class _Reader:
    def __init__(self, path: Path, handle, size: int, damage: Damage) -> None:
        self.path, self.handle, self.size, self.damage = path, handle, size, damage
        self.crc = 0  # running CRC of the data section (everything before DataEnd)
        self.crc_valid = True  # false once a resync skipped bytes (the CRC then cannot match)
        self.channels: set[int] = damage.channels_seen
        self.footer_intact = self._footer_intact()

    def _footer_intact(self) -> bool:
        """Whether the file ends with a footer record and the closing magic (so it is not cut short)."""
        if self.size < 2 * len(MAGIC) + 9 + 20:
            return False
        self.handle.seek(self.size - len(MAGIC) - 29)
        tail = self.handle.read(29 + len(MAGIC))
        opcode, length = _HEAD.unpack_from(tail)
        return tail.endswith(MAGIC) and opcode == Opcode.FOOTER and length == 20

    def read(self, n: int) -> bytes:
        data = self.handle.read(n)
        self.crc = zlib.crc32(data, self.crc)
        return data

    def records(self) -> Iterator[Any]:
        handle, size, damage = self.handle, self.size, self.damage
        handle.seek(0)
        self.read(len(MAGIC))
        position = len(MAGIC)
        while True:
            if position >= size:
                raise Truncated()
            crc_before = self.crc
            head = self.read(9)
            if len(head) < 9:
                raise Truncated()
            opcode, length = _HEAD.unpack(head)
            end = position + 9 + length
            if opcode == 0 or end > size:
                if end > size and not self.footer_intact:
                    raise Truncated()
                what = "zeroed bytes (opcode 0)" if opcode == 0 else f"a record length ({length}) past the end of the file"
                position = self._resync(position, what)
                if position is None:
                    return
                continue
            if opcode == Opcode.DATA_END:
                body = self.read(length)
                record = self._parse(opcode, body, position)
                if record is not None and self.crc_valid and record.data_section_crc not in (0, crc_before):
                    damage.data_crc_mismatch = True
                    damage.note(position, "the data section's CRC does not match its bytes")
                position = end
                continue
            body = self.read(length)
            if opcode == Opcode.CHUNK:
                damage.chunks_seen += 1
                damage._after_damaged_chunk = False
                yield from self._chunk(body, position)
            elif opcode == Opcode.MESSAGE:  # unchunked files
                message = self._message(body, 0, len(body), position)
                if message is None:
                    damage.regions += 1
                    damage.note(position, f"a message record is {length} bytes, shorter than its header")
                else:
                    damage.read_per_channel[message.channel_id] = damage.read_per_channel.get(message.channel_id, 0) + 1
                    yield message
            else:
                record = self._parse(opcode, body, position)
                if record is None:
                    pass
                elif type(record) is Footer:
                    return
                elif type(record) is Statistics:
                    damage.statistics = record
                elif type(record) is MessageIndex:
                    if damage._after_damaged_chunk:
                        damage._index_lost[record.channel_id] = damage._index_lost.get(record.channel_id, 0) + len(record.records)
                else:
                    if type(record) is Channel:
                        self.channels.add(record.id)
                    yield record
            position = end

    def _parse(self, opcode: int, body: bytes, position: int) -> Any:
        reader = _READERS.get(opcode)
        if reader is None:
            return None  # unknown (future or private) record kinds are skipped, as the spec asks
        try:
            return reader(ReadDataStream(BytesIO(body)))
        except Exception as exc:  # struct.error, UnicodeDecodeError, EndOfFile, ...
            self.damage.regions += 1
            self.damage.note(position, f"a {Opcode(opcode).name.lower()} record cannot be parsed ({type(exc).__name__})")
            return None

    def _message(self, data: bytes, start: int, stop: int, position: int) -> Message | None:
        if stop - start < _MESSAGE.size:
            return None
        channel, sequence, log_time, publish_time = _MESSAGE.unpack_from(data, start)
        return Message(channel_id=channel, sequence=sequence, log_time=log_time, publish_time=publish_time,
                       data=data[start + _MESSAGE.size: stop])

    def _chunk(self, body: bytes, position: int) -> Iterator[Any]:
        damage = self.damage
        try:
            chunk = Chunk.read(ReadDataStream(BytesIO(body)))
            data = _decompress(chunk)
        except Exception as exc:
            self._damaged_chunk(position, f"a chunk cannot be decompressed ({type(exc).__name__}: {exc})")
            return
        if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
            self._damaged_chunk(position, "a chunk fails its CRC")
            return
        offset, total = 0, len(data)
        unpack_head, unpack_message, message_size = _HEAD.unpack_from, _MESSAGE.unpack_from, _MESSAGE.size
        counts = damage.read_per_channel
        while offset < total:
            if total - offset < 9:
                self._damaged_chunk(position, f"a chunk ends inside a record header (at {offset} of {total} bytes)")
                return
            opcode, length = unpack_head(data, offset)
            start, stop = offset + 9, offset + 9 + length
            if stop > total:
                self._damaged_chunk(position, f"a record length ({length}) inside a chunk runs past its end")
                return
            if opcode == Opcode.MESSAGE:
                if length < message_size:
                    self._damaged_chunk(position, f"a message record inside a chunk is {length} bytes, shorter than its header")
                    return
                channel, sequence, log_time, publish_time = unpack_message(data, start)
                counts[channel] = counts.get(channel, 0) + 1
                yield Message(channel_id=channel, sequence=sequence, log_time=log_time, publish_time=publish_time,
                              data=data[start + message_size: stop])
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                stream = ReadDataStream(BytesIO(data[start:stop]))
                try:
                    record = (Schema.read if opcode == Opcode.SCHEMA else Channel.read)(stream)
                except Exception as exc:
                    self._damaged_chunk(position, f"a {Opcode(opcode).name.lower()} record inside a chunk cannot be parsed ({type(exc).__name__})")
                    return
                if stream.count != length:
                    self._damaged_chunk(position, f"a {Opcode(opcode).name.lower()} record inside a chunk does not fill its length")
                    return
                if type(record) is Channel:
                    self.channels.add(record.id)
                yield record
            else:
                self._damaged_chunk(position, f"a chunk holds a record of kind {opcode:#04x} (only schemas, channels, messages belong there)")
                return
            offset = stop

    def _damaged_chunk(self, position: int, text: str) -> None:
        self.damage.chunks += 1
        self.damage._after_damaged_chunk = True
        self.damage.note(position, text)

    def _resync(self, position: int, what: str) -> int | None:
        """After unreadable bytes at ``position``: the offset of the next plausible record, or None (end)."""
        damage = self.damage
        damage.regions += 1
        damage.note(position, f"{what}; skipped to the next readable record")
        self.crc_valid = False
        handle = self.handle
        handle.seek(position + 1)
        base = position + 1
        window = handle.read(min(self.size - base, 1 << 24))
        while window:
            candidate = _next_candidate(window, self.channels, base, self.size)
            if candidate is not None:
                handle.seek(candidate)
                return candidate
            if base + len(window) >= self.size:
                break
            base += len(window) - 64  # overlap, so a header across the boundary is seen
            handle.seek(base)
            window = handle.read(min(self.size - base, 1 << 24))
        damage.note(self.size, "no readable record after the damage")
        return None


def _next_candidate(window: bytes, channels: set[int], base: int, size: int) -> int | None:
    """The first offset in ``window`` where a chunk, a message of a known channel or the data end plausibly starts."""
    best = None
    for opcode in (Opcode.CHUNK, Opcode.MESSAGE, Opcode.DATA_END):
        marker = bytes([opcode])
        at = window.find(marker)
        limit = len(window) - 9 if best is None else best - base
        while 0 <= at <= limit:
            if _plausible(window, at, opcode, channels, base, size):
                best = base + at if best is None else min(best, base + at)
                break
            at = window.find(marker, at + 1)
    return best


def _plausible(window: bytes, at: int, opcode: int, channels: set[int], base: int, size: int) -> bool:
    if at + 9 > len(window):
        return False
    _, length = _HEAD.unpack_from(window, at)
    if base + at + 9 + length > size:
        return False
    if opcode == Opcode.DATA_END:
        return length == 4
    if opcode == Opcode.MESSAGE:
        if length < _MESSAGE.size or at + 9 + _MESSAGE.size > len(window):
            return False
        channel = struct.unpack_from("<H", window, at + 9)[0]
        return channel in channels
    # chunk: its fixed fields must describe its own length
    if at + 9 + _CHUNK_FIXED.size > len(window):
        return False
    start, stop, uncompressed, _, name_length = _CHUNK_FIXED.unpack_from(window, at + 9)
    if start > stop or name_length > 8 or uncompressed > MAX_CHUNK_BYTES:
        return False
    name_at = at + 9 + _CHUNK_FIXED.size
    if name_at + name_length + 8 > len(window):
        return False
    if window[name_at:name_at + name_length] not in (b"", b"zstd", b"lz4"):
        return False
    data_length = struct.unpack_from("<Q", window, name_at + name_length)[0]
    return data_length == length - _CHUNK_FIXED.size - name_length - 8


def _decompress(chunk: Chunk) -> bytes:
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise ValueError(f"states {chunk.uncompressed_size} uncompressed bytes, more than {MAX_CHUNK_BYTES}")
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        decompressor = lz4.frame.LZ4FrameDecompressor()
        data = decompressor.decompress(chunk.data, max_length=chunk.uncompressed_size + 1)
    else:
        raise ValueError(f"unknown compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"decompressed to {len(data)} bytes, the chunk states {chunk.uncompressed_size}")
    return data
