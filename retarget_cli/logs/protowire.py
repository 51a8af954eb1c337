"""Hand-written protobuf wire-format readers for the Foxglove SDK's ``FrameTransforms``,
``FrameTransform`` and ``JointStates`` (the fast path of ``protobuf.py``, as ``cdr.py`` is for ROS 2).

Guarantees:

- Used only for a message type whose descriptor (the one ``mcap_protobuf`` builds from the file's
  ``FileDescriptorSet``) has exactly the standard layout, every field of every message type reached
  (``standard_kind``): field numbers, types, labels, presence, oneofs and defaults are compared
  with ``_STANDARD``, and the wire tags read are derived from that table.
- A reader returns what protobuf's own parser gives for the same bytes (names and values bit for
  bit) or raises ``WireError``; it never accepts bytes protobuf refuses. ``WireError`` covers
  malformed bytes (truncated, a length past the end, field number 0, wire types 6/7, a varint over
  10 bytes, a tag over 5 bytes, invalid UTF-8 in a string field) and what is left to protobuf:
  groups (wire types 3/4, which protobuf skips as unknown fields) and messages matching no
  template once the generic loop has stopped (below). ``protobuf.py`` hands such a message to the
  generic decoder, which reads it or raises.
- Protobuf's semantics: the last value of a singular field wins, a submessage given twice merges
  (translation axes of both, later wins), a known field number with another wire type is an
  unknown field, unknown fields are skipped by wire type, submessages read or not (timestamp,
  rotation) are checked as protobuf checks them, an absent translation axis is 0.0, an absent
  joint position NaN.

Speed (templates): the SDK writes the messages of a stream with the same bytes except the values
of fixed-size fields (translations, rotations, joint positions and velocities) and of varints
(timestamps). A fixed-size value never changes how the rest parses, nor does a varint's value as
long as its length (its continuation bits) stays. A reader keeps templates per message length: a
mask of the bytes that decide the parse (tags, lengths, strings, continuation bits) compared in one
big-integer operation, and a ``struct`` format reading the values. A message matching a template
parses as the template did: its names are the template's. Other messages (a translation axis of
exactly 0.0, which the writer omits; a joint missing) go through the generic loop, which makes them
templates, while that pays off (``_MAX_TEMPLATES``, ``_AHEAD``); then to protobuf's decoder (the
pure-Python loop is several times slower than protobuf's C parser plus copying the values out of
its objects, the old path), so a stream whose layouts never repeat reads about as fast as before.
"""

from __future__ import annotations

import struct
from typing import Any

from google.protobuf.descriptor import FieldDescriptor

_NAN = float("nan")
_DOUBLE = struct.Struct("<d")
_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5
_MAX_TEMPLATES = 64  # messages the generic loop parses per reader, at most (it is slower than protobuf's)
_AHEAD = 16  # ... and at most this many more than the messages templates have served
_PER_LENGTH = 8  # templates kept per message length (one FrameTransform per message: names of equal length)


class WireError(ValueError):
    """The bytes are not a message this reader decodes (malformed, or left to protobuf)."""


# ----------------------------------------------------------------------------- the standard layout

_D, _S, _M = FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_MESSAGE
_TIMESTAMP = "google.protobuf.Timestamp"


def _scalar(number: int, ftype: int, default: Any = 0.0, optional: bool = False) -> tuple:
    return (number, ftype, False, False, None, optional, 1 if optional else 0, default)


def _message(number: int, name: str, repeated: bool = False) -> tuple:
    return (number, _M, repeated, False, name, not repeated, 0, None)


_DOUBLES3 = {"x": _scalar(1, _D), "y": _scalar(2, _D), "z": _scalar(3, _D)}
#: Field signature per message type (``_signature``): number, type, repeated, required, message
#: type, presence, size of its oneof (1: proto3 ``optional``), default.
_STANDARD: dict[str, dict[str, tuple]] = {
    _TIMESTAMP: {"seconds": _scalar(1, FieldDescriptor.TYPE_INT64, 0), "nanos": _scalar(2, FieldDescriptor.TYPE_INT32, 0)},
    "foxglove.Vector3": _DOUBLES3,
    "foxglove.Quaternion": {**_DOUBLES3, "w": _scalar(4, _D)},
    "foxglove.FrameTransform": {
        "timestamp": _message(1, _TIMESTAMP),
        "parent_frame_id": _scalar(2, _S, ""),
        "child_frame_id": _scalar(3, _S, ""),
        "translation": _message(4, "foxglove.Vector3"),
        "rotation": _message(5, "foxglove.Quaternion"),
    },
    "foxglove.FrameTransforms": {"transforms": _message(1, "foxglove.FrameTransform", repeated=True)},
    "foxglove.JointState": {
        "name": _scalar(1, _S, ""),
        **{name: _scalar(n, _D, optional=True) for n, name in enumerate(("position", "velocity", "acceleration", "effort"), 2)},
    },
    "foxglove.JointStates": {
        "timestamp": _message(1, _TIMESTAMP),
        "joints": _message(2, "foxglove.JointState", repeated=True),
    },
}
#: Message types the readers decode as the top-level message.
KINDS = ("foxglove.FrameTransforms", "foxglove.FrameTransform", "foxglove.JointStates")


def _signature(field: Any) -> tuple:
    message = field.message_type.full_name if field.message_type is not None else None
    oneof = len(field.containing_oneof.fields) if field.containing_oneof is not None else 0
    default = None if message is not None or field.is_repeated else field.default_value
    return (field.number, field.type, field.is_repeated, field.is_required, message, field.has_presence, oneof, default)


def _is_standard(descriptor: Any, seen: set[str]) -> bool:
    name = descriptor.full_name
    if name in seen:
        return True
    seen.add(name)
    expected = _STANDARD.get(name)
    if expected is None or descriptor.is_extendable:  # an extension could add a parsed (checked) field
        return False
    found = {field.name: _signature(field) for field in descriptor.fields}
    if found != expected:
        return False
    return all(_is_standard(f.message_type, seen) for f in descriptor.fields if f.message_type is not None)


def standard_kind(descriptor: Any) -> str | None:
    """The message type's full name if it is one of ``KINDS`` with the standard layout, else None."""
    if descriptor.full_name not in KINDS:
        return None
    return descriptor.full_name if _is_standard(descriptor, set()) else None


def _tag(message: str, field: str, wire_type: int) -> int:
    return _STANDARD[message][field][0] << 3 | wire_type


_TRANSFORMS = _tag("foxglove.FrameTransforms", "transforms", _LEN)
_T_TIMESTAMP = _tag("foxglove.FrameTransform", "timestamp", _LEN)
_PARENT = _tag("foxglove.FrameTransform", "parent_frame_id", _LEN)
_CHILD = _tag("foxglove.FrameTransform", "child_frame_id", _LEN)
_TRANSLATION = _tag("foxglove.FrameTransform", "translation", _LEN)
_ROTATION = _tag("foxglove.FrameTransform", "rotation", _LEN)
_X, _Y, _Z = (_tag("foxglove.Vector3", axis, _I64) for axis in "xyz")
_J_TIMESTAMP = _tag("foxglove.JointStates", "timestamp", _LEN)
_JOINTS = _tag("foxglove.JointStates", "joints", _LEN)
_NAME = _tag("foxglove.JointState", "name", _LEN)
_POSITION = _tag("foxglove.JointState", "position", _I64)


# ----------------------------------------------------------------------------- wire primitives


class _Found:
    """Where the generic loop saw the values of one message that do not change how it parses (for
    its template): fixed-size values and the value bits of varints not read."""

    __slots__ = ("read", "fixed", "varints")

    def __init__(self) -> None:
        self.read: list[int] = []  # offsets of the doubles returned, in order (-1: absent, the default)
        self.fixed: list[tuple[int, int]] = []  # (offset, size) of the other 8- and 4-byte values
        self.varints: list[tuple[int, int]] = []  # (start, stop) of varint values not read (timestamps)


def _varint(data: bytes, pos: int, end: int) -> tuple[int, int]:
    value = shift = 0
    while pos < end and shift < 70:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if byte < 0x80:
            return value, pos
        shift += 7
    raise WireError(f"truncated or over-long varint at byte {pos}")


def _tag_at(data: bytes, pos: int, end: int) -> tuple[int, int]:
    """(tag, position after it). A tag is a varint of up to 5 bytes (protobuf's limit), over-long
    forms included (protobuf reads them by value), with a field number from 1 to 2**29 - 1."""
    tag = data[pos]
    if tag >= 0x80:
        tag, after = _varint(data, pos, end)
        if after - pos > 5 or tag >> 32 or tag < 8:
            raise WireError(f"invalid field tag at byte {pos}")
        return tag, after
    if tag < 8:
        raise WireError(f"field number 0 at byte {pos}")
    return tag, pos + 1


def _skip(data: bytes, pos: int, end: int, tag: int, found: _Found) -> int:
    """Position after the value of a field not read (``pos``: just after its tag)."""
    wire_type = tag & 7
    if wire_type == _VARINT:
        after = _varint(data, pos, end)[1]
        found.varints.append((pos, after))
        return after
    if wire_type == _I64:
        found.fixed.append((pos, 8))
        pos += 8
    elif wire_type == _LEN:
        length, pos = _varint(data, pos, end)
        pos += length
    elif wire_type == _I32:
        found.fixed.append((pos, 4))
        pos += 4
    else:  # 3/4: groups (left to protobuf); 6/7: invalid
        raise WireError(f"wire type {wire_type} at byte {pos}")
    if pos > end:
        raise WireError("field runs past the end of its message")
    return pos


def _span(data: bytes, pos: int, end: int) -> tuple[int, int]:
    """(start, stop) of a length-delimited value whose length varint is at ``pos``."""
    if pos >= end:
        raise WireError("message ends after a field tag")
    length, start = _varint(data, pos, end)
    if start + length > end:
        raise WireError(f"field of {length} bytes runs past the end of its message")
    return start, start + length


def _string(data: bytes, start: int, stop: int) -> str:
    try:
        return data[start:stop].decode("utf-8")
    except UnicodeDecodeError:
        raise WireError("string field is not valid UTF-8") from None


def _double(data: bytes, pos: int, end: int) -> float:
    if pos + 8 > end:
        raise WireError("double runs past the end of its message")
    return _DOUBLE.unpack_from(data, pos)[0]


def _scalars(data: bytes, pos: int, end: int, found: _Found) -> None:
    """Check a message whose fields are all scalars (Timestamp, Quaternion) as protobuf parses it."""
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        pos = _skip(data, pos, end, tag, found)


# ----------------------------------------------------------------------------- generic loops


def _translation(data: bytes, pos: int, end: int, axes: list, found: _Found) -> None:
    """Merge a Vector3 into ``axes`` = [x, y, z, offset of x, of y, of z] (offset -1: absent)."""
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        if tag == _X or tag == _Y or tag == _Z:
            axis = (tag >> 3) - 1
            axes[axis] = _double(data, pos, end)
            if axes[axis + 3] >= 0:
                found.fixed.append((axes[axis + 3], 8))  # overwritten: not read
            axes[axis + 3] = pos
            pos += 8
        else:
            pos = _skip(data, pos, end, tag, found)


def _transform(data: bytes, pos: int, end: int, found: _Found) -> tuple[str, str, float, float, float]:
    """(parent, child, x, y, z) of a FrameTransform in ``data[pos:end]``."""
    parent = child = ""
    axes = [0.0, 0.0, 0.0, -1, -1, -1]
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        if tag == _CHILD or tag == _PARENT or tag == _TRANSLATION or tag == _ROTATION or tag == _T_TIMESTAMP:
            start, pos = _span(data, pos, end)
            if tag == _CHILD:
                child = _string(data, start, pos)
            elif tag == _PARENT:
                parent = _string(data, start, pos)
            elif tag == _TRANSLATION:
                _translation(data, start, pos, axes, found)
            else:  # rotation, timestamp: checked, not read
                _scalars(data, start, pos, found)
        else:
            pos = _skip(data, pos, end, tag, found)
    found.read += axes[3:]
    return parent, child, axes[0], axes[1], axes[2]


def _transforms(data: bytes, single: bool, found: _Found) -> list[tuple[str, str, float, float, float]]:
    """Every transform of a FrameTransforms (or the one FrameTransform if ``single``)."""
    end = len(data)
    if single:
        return [_transform(data, 0, end, found)]
    transforms = []
    pos = 0
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        if tag == _TRANSFORMS:
            start, pos = _span(data, pos, end)
            transforms.append(_transform(data, start, pos, found))
        else:
            pos = _skip(data, pos, end, tag, found)
    return transforms


def _joint(data: bytes, pos: int, end: int, found: _Found) -> tuple[str, float]:
    name = ""
    position = _NAN
    offset = -1
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        if tag == _NAME:
            start, pos = _span(data, pos, end)
            name = _string(data, start, pos)
        elif tag == _POSITION:
            position = _double(data, pos, end)
            if offset >= 0:
                found.fixed.append((offset, 8))  # overwritten: not read
            offset = pos
            pos += 8
        else:
            pos = _skip(data, pos, end, tag, found)
    found.read.append(offset)
    return name, position


def _joint_states(data: bytes, found: _Found) -> tuple[list[str], list[float]]:
    names: list[str] = []
    positions: list[float] = []
    end = len(data)
    pos = 0
    while pos < end:
        tag, pos = _tag_at(data, pos, end)
        if tag == _JOINTS or tag == _J_TIMESTAMP:
            start, pos = _span(data, pos, end)
            if tag == _JOINTS:
                name, position = _joint(data, start, pos, found)
                names.append(name)
                positions.append(position)
            else:
                _scalars(data, start, pos, found)
        else:
            pos = _skip(data, pos, end, tag, found)
    return names, positions


def parse_transforms(data: bytes, single: bool = False) -> tuple[list[str], list[float]]:
    """Child frame ids and flat translations ``[x0, y0, z0, x1, ...]`` of a FrameTransforms (or of
    one FrameTransform if ``single``), by the generic loop."""
    transforms = _transforms(data, single, _Found())
    return [t[1] for t in transforms], [v for t in transforms for v in t[2:]]


def read_parents(data: bytes, single: bool = False) -> list[str]:
    """Parent frame ids of a FrameTransforms (or of one FrameTransform), by the generic loop."""
    return [t[0] for t in _transforms(data, single, _Found())]


def parse_joint_states(data: bytes) -> tuple[list[str], list[float]]:
    """Names and positions (radians; NaN: a joint given without one) of a JointStates, by the generic loop."""
    return _joint_states(data, _Found())


# ----------------------------------------------------------------------------- templates


class _Template:
    """One message's bytes, as a mask of those that decide how it parses, and its values read."""

    __slots__ = ("mask", "expected", "values", "names")

    def __init__(self, data: bytes, found: _Found, names: tuple[str, ...]) -> None:
        mask = bytearray(b"\xff" * len(data))  # tags, lengths, strings: must be the template's
        for start, stop in found.varints:
            mask[start:stop] = b"\x80" * (stop - start)  # only the continuation bits: the same length
        for start, size in [*found.fixed, *((offset, 8) for offset in found.read)]:
            mask[start : start + size] = bytes(size)  # any value
        self.mask = int.from_bytes(mask, "little")
        self.expected = int.from_bytes(data, "little") & self.mask
        layout, pos = ["<"], 0
        for offset in found.read:  # increasing, each after its own tag: offset > pos
            layout.append(f"{offset - pos}xd")
            pos = offset + 8
        self.values = struct.Struct("".join(layout) + (f"{len(data) - pos}x" if len(data) > pos else ""))
        self.names = names


class _Reader:
    """``bytes -> (names, values)``: a template's when the message matches one, else the generic
    loop's (making a template of it) while the loop pays off (``_parse_allowed``), else ``WireError``.
    ``hits`` counts messages served by a template."""

    def __init__(self) -> None:
        self.hits = 0
        self._templates: dict[int, list[_Template]] = {}
        self._parsed = 0

    def _parse(self, data: bytes, found: _Found) -> tuple[tuple[str, ...], list[float]]:
        raise NotImplementedError

    def _parse_allowed(self) -> bool:
        # At most _MAX_TEMPLATES, and at most _AHEAD more than the messages templates served: a
        # stream whose layouts never repeat soon goes to protobuf's (faster) decoder.
        return self._parsed < _MAX_TEMPLATES and self._parsed < self.hits + _AHEAD

    def __call__(self, data: bytes) -> tuple[Any, Any]:
        templates = self._templates.get(len(data))
        if templates:
            value = int.from_bytes(data, "little")
            for template in templates:
                if value & template.mask == template.expected:
                    self.hits += 1
                    return template.names, template.values.unpack(data)
        if not self._parse_allowed():
            raise WireError("no template for this message")
        self._parsed += 1
        found = _Found()
        names, values = self._parse(data, found)
        read = found.read
        # A template only when every value read is in the message, in output order (as the SDK writes).
        if all(offset >= 0 for offset in read) and all(a < b for a, b in zip(read, read[1:])):
            kept = self._templates.setdefault(len(data), [])
            kept.insert(0, _Template(data, found, names))
            del kept[_PER_LENGTH:]
        return names, values


class TransformsReader(_Reader):
    """``bytes -> (child frame ids, flat translations [x0, y0, z0, x1, ...])`` (sequences) of a
    FrameTransforms, or of one FrameTransform per message if ``single``."""

    def __init__(self, single: bool = False) -> None:
        super().__init__()
        self.single = single

    def _parse(self, data: bytes, found: _Found) -> tuple[tuple[str, ...], list[float]]:
        transforms = _transforms(data, self.single, found)
        return tuple(t[1] for t in transforms), [v for t in transforms for v in t[2:]]


class JointStatesReader(_Reader):
    """``bytes -> (joint names, positions)`` (sequences; NaN: a joint given without a position)."""

    def _parse(self, data: bytes, found: _Found) -> tuple[tuple[str, ...], list[float]]:
        names, positions = _joint_states(data, found)
        return tuple(names), positions
