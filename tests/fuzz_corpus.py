"""A seeded mutation corpus over the inputs a user hands the tool (issue 11): MCAP logs, ROS 1 ``.bag``
and rosbag2 ``.db3`` recordings, BVH clips, model files, robot configs, URDFs.

``build_base(folder)`` writes the unmutated inputs once: a 30 s cut of ``sample_logs/herb_unnatural.mcap``
(rewritten by the project's own writer: every topic, the metadata and the examples in that window),
the two other bundled samples, a model trained on the cut, ``configs/herb.yaml`` with an absolute
URDF path, HERB's URDF, an openni_tracker ``.bag`` and the same messages as a rosbag2 ``.db3`` (3 s,
per-joint ``/tf`` and ``JointState`` examples, written with rosbags' writers by
``tests/test_logs_bags.write_bag``), and a 4 s CMU-style BVH clip (``tests/test_logs_bvh.bvh_text``)
with an examples file for it. ``mutants(base, count, seed)`` yields ``Mutant``s, the same bytes for the
same seed: byte-level damage (bit flips, overwritten, zeroed, deleted, duplicated or inserted
stretches, truncation; MCAP, ``.bag``, ``.db3``), MCAP record-level damage (a zeroed, removed or
CRC-failing chunk, a record length inside a CRC-valid chunk pointing past its end, a huge top-level
length), text-level mutations of YAML and URDF (numbers made huge, non-finite, negative or 400
digits long, values made lists, mappings, deep nesting, billion-laughs aliases or long strings,
lines deleted, duplicated or re-indented, bad UTF-8; URDF names duplicated, joints cycled, axes and
origins with 2, 4 or non-finite components, arm joints made fixed) and of BVH (numbers made huge,
non-finite or not numbers, CHANNELS counts and names wrong, braces unbalanced, ``Frames``/``Frame
Time`` wrong, joints renamed, lines deleted or duplicated). Issue 20 added: keys given twice and
100,000-character names and keys in every YAML kind, an examples file for the cut (``examples``
kind: times out of range, 1e10, int64's maximum, 1e308, NaN, negative), MCAP messages whose log time
is 2^63 or more and JSON numbers of 1e308, 100,000-character BVH joint names.

``failure_of(mutant, code, err, raw_warnings)`` judges a run: a traceback, another exit code or
exit 2 without one ``error:`` line, a stderr line longer than ``LINE_BOUND`` (an unshortened
quote), a raw Python warning, or a silent loss: a mutant whose damage must be noticed (``notice``:
a key twice must be refused; an example out of range or a log time past int64 must be refused or
warned about) run to exit 0 without a word.

``Mutant.command(folder, base)`` is the ``retarget`` command line that reads it. Used by
``tests/test_fuzz.py`` (in-process, time-budgeted) and ``benchmarks/fuzz.py`` (the real executable
under a memory limit and a timeout).
"""

from __future__ import annotations

import random
import re
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_logs"
CUT_SECONDS = 30.0

KINDS = ("mcap", "bag", "db3", "bvh", "model", "config", "urdf", "examples")
#: One cycle of the kinds, in the order mutants are made: a budgeted run (tests/test_fuzz.py) that
#: stops early has run every kind in these proportions (4 MCAP : 1 bag : 1 db3 : 2 BVH : 2 model :
#: 2 config : 1 URDF : 1 examples; MCAP has the most ways to break, BVH is text parsed by our own code).
ORDER = ("mcap", "bvh", "model", "bag", "config", "mcap", "urdf", "db3", "mcap", "bvh", "model", "config", "mcap",
         "examples")
SUFFIX = {"mcap": ".mcap", "bag": ".bag", "db3": ".db3", "bvh": ".bvh", "model": ".yaml", "config": ".yaml",
          "urdf": ".urdf", "examples": ".yaml"}
#: Every stderr line must be shorter than this: names are quoted shortened (``errors.clipped``).
LINE_BOUND = 1_000
#: A 100,000-character name; YAML values hold at most 65,536 characters, so there a 60,000-character one too.
HUGE = 100_000
HUGE_YAML = 60_000


@dataclass(frozen=True)
class Base:
    """The unmutated inputs, written by ``build_base``."""

    folder: Path
    session: Path  # the 30 s cut (the session every model/config/URDF mutant is run on)
    mcaps: tuple[Path, ...]  # MCAP files mutated: the cut and the bundled samples
    model: Path
    config: Path
    urdf: Path
    bag: Path  # ROS 1 openni_tracker recording with examples
    db3: Path  # the same messages as a rosbag2 SQLite file (read on its own, without metadata.yaml)
    bvh: Path  # a motion-capture clip (no examples of its own) ...
    bvh_examples: Path  # ... and an examples file for it (train --examples)
    examples: Path  # an examples file for the cut (``examples`` mutants)


@dataclass(frozen=True)
class Mutant:
    kind: str  # one of KINDS
    name: str  # what was done, for reports
    data: bytes
    index: int
    #: What the run must do about the damage: None (anything clean), "refuse" (exit 2), or a regex that
    #: what it prints must match when it exits 0 (else it is a silent loss; see ``failure_of``).
    notice: str | None = None

    def write(self, folder: Path, base: Base) -> Path:
        """Write the mutant into ``folder`` (with a config pointing at it, for URDFs); return its path."""
        path = folder / f"mutant{SUFFIX[self.kind]}"
        path.write_bytes(self.data)
        if self.kind == "urdf":
            config = base.config.read_text().replace(str(base.urdf), str(path))
            (folder / "urdf_config.yaml").write_text(config)
        return path

    def command(self, folder: Path, base: Base) -> list[str]:
        """The ``retarget`` arguments that read this mutant, writing any output into ``folder``."""
        path = self.write(folder, base)
        out = folder / "out"
        out.mkdir(exist_ok=True)
        pick = self.index % 5
        if self.kind == "mcap":
            if pick == 0:
                return ["train", str(path), "--out", str(out / "model.yaml")]
            if pick == 1:
                return ["audit", str(path)]
            return ["inspect", str(path)] + (["--json"] if pick == 2 else [])
        if self.kind in ("bag", "db3", "bvh"):  # train (a clip with the examples file), replay, convert, inspect
            if pick == 0:
                extra = ["--examples", str(base.bvh_examples)] if self.kind == "bvh" else []
                return ["train", str(path), *extra, "--out", str(out / "model.yaml")]
            if pick == 1:
                return ["replay", str(path), "--prior-only", "--out", str(out / "run.rrd")]
            if pick == 2:
                return ["convert", str(path), "--out", str(out / "converted.mcap")]
            return ["inspect", str(path)] + (["--json"] if pick == 3 else [])
        if self.kind == "examples":
            if pick in (0, 1):
                return ["train", str(base.session), "--examples", str(path), "--out", str(out / "model.yaml")]
            return ["inspect" if pick in (2, 3) else "audit", str(base.session), "--examples", str(path)]
        if self.kind == "model":
            if pick in (0, 1):
                return ["replay", str(base.session), "--model", str(path), "--out", str(out / "run.rrd")]
            return ["train", str(base.session), "--prior", str(path), "--out", str(out / "model.yaml")]
        config = str(path) if self.kind == "config" else str(folder / "urdf_config.yaml")
        if pick == 0:
            return ["train", str(base.session), "--config", config, "--out", str(out / "model.yaml")]
        if pick == 1 and self.kind == "urdf":
            return ["replay", str(base.session), "--config", config, "--prior-only", "--out", str(out / "run.rrd")]
        return ["inspect", str(base.session), "--config", config]


# ----------------------------------------------------------------------------- the base inputs


def build_base(folder: Path) -> Base:
    """Write the unmutated inputs into ``folder`` (about a second)."""
    from retarget_cli.config import bundled_config_dir, load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.logs.writer import write_session
    from retarget_cli.model_io import make_provenance, save_model
    from retarget_cli.priors import LinearPrior
    from retarget_cli.retargeter import TrainingSettings, session_examples, train
    from retarget_cli.robot import joint_limits
    from retarget_cli.session import Examples
    from retarget_cli.skeleton import arm_angles

    folder.mkdir(parents=True, exist_ok=True)
    full = read_session(SAMPLES / "herb_unnatural.mcap")
    keep = full.times_ns < full.times_ns[0] + int(CUT_SECONDS * 1e9)
    frames = int(keep.sum())
    chosen = full.examples.frame_index < frames
    examples = Examples(times_ns=full.examples.times_ns[chosen], frame_index=full.examples.frame_index[chosen],
                        joint_names=full.examples.joint_names, targets=full.examples.targets[chosen])
    cut = replace(full, times_ns=full.times_ns[:frames], positions=full.positions[:frames], examples=examples,
                  intended=None if full.intended is None else full.intended[:frames], warnings=(), damage=None)
    session = folder / "session.mcap"
    metadata = {k: v for k, v in full.metadata.items() if k not in ("format", "robot")}
    write_session(session, cut, metadata=metadata)

    config = load_robot_config("herb_unnatural")
    log = read_session(session, config)
    limits = joint_limits(config)
    angles = arm_angles(log, config, limits)
    prior = LinearPrior.from_config(config, "unnatural")
    result = train(session_examples(log, config, angles.values, ()), prior,
                   TrainingSettings.from_kernel_defaults(config.kernel), curvature_search=False)
    model = folder / "model.yaml"
    save_model(model, result, config, make_provenance(config, session))

    urdf = folder / "herb_wam.urdf"
    urdf.write_bytes((bundled_config_dir() / "robots" / "herb_wam.urdf").read_bytes())
    text = (bundled_config_dir() / "herb.yaml").read_text()
    config_path = folder / "herb.yaml"
    config_path.write_text(re.sub(r"(?m)^urdf: .*$", f"urdf: {urdf}", text))
    mcaps = (session, SAMPLES / "herb_natural.mcap", SAMPLES / "herb_ros2.mcap")
    extra = folder / "session_examples.yaml"  # three corrections within the cut (seconds from its first frame)
    extra.write_text("examples:\n" + "".join(f"  - t: {t}\n    joints:\n      /j1: {3.3 + 0.1 * k}\n      /j2: 0.6\n"
                                             f"      /j4: 1.2\n" for k, t in enumerate((4.5, 12.25, 21.0))))
    return Base(folder, session, mcaps, model, config_path, urdf, *_bags(folder), *_bvh(folder), extra)


def _bags(folder: Path) -> tuple[Path, Path]:
    """A ROS 1 ``.bag`` and a rosbag2 ``.db3`` of one openni_tracker recording (90 frames, 4 examples)."""
    from test_logs_bags import write_bag  # the tests' bag writer (rosbags' own writers)
    from test_logs_realistic import openni_stream, skeleton_of, truth

    messages, firsts = openni_stream(skeleton_of(truth(90)), seed=7, second_user=range(20, 40))
    examples = [(int(firsts[k]) + 1_000_000, {"/j1": 3.6 + 0.02 * i, "/j2": 0.5, "/j4": 1.1})
                for i, k in enumerate((10, 35, 60, 80))]
    bag = folder / "openni.bag"
    write_bag(bag, messages, examples, "bag")
    write_bag(folder / "openni_rosbag2", messages, examples, "rosbag2")
    db3 = folder / "openni.db3"
    db3.write_bytes(next((folder / "openni_rosbag2").glob("*.db3")).read_bytes())
    return bag, db3


def _bvh(folder: Path) -> tuple[Path, Path]:
    """A BVH clip (120 frames at 30 Hz, CMU names, centimetres) and an examples file for it."""
    from test_logs_bvh import bvh_text, motion  # the tests' clip writer

    clip = folder / "clip.bvh"
    clip.write_text(bvh_text(motion(120, seed=2), frame_time=1 / 30))
    examples = folder / "clip_examples.yaml"
    examples.write_text("examples:\n" + "".join(f"  - {{t: {t}, joints: {{/j1: {3.3 + 0.1 * k}, /j2: 0.6, /j4: 1.2}}}}\n"
                                               for k, t in enumerate((0.5, 1.5, 2.5, 3.5))))
    return clip, examples


# ----------------------------------------------------------------------------- mutations


def mutants(base: Base, count: int, seed: int = 0) -> Iterator[Mutant]:
    """``count`` mutants, kinds in the proportions of ``ORDER``, seeded."""
    rng = random.Random(seed)
    sources = {
        "mcap": [p.read_bytes() for p in base.mcaps],
        "bag": [base.bag.read_bytes()],
        "db3": [base.db3.read_bytes()],
        "bvh": [base.bvh.read_bytes()],
        "model": [base.model.read_bytes()],
        "config": [base.config.read_bytes()],
        "urdf": [base.urdf.read_bytes()],
        "examples": [base.examples.read_bytes()],
    }
    for index in range(count):
        kind = ORDER[index % len(ORDER)]
        # mostly the small cut: the bundled samples are 4x larger and slower to read
        source = sources[kind][0 if kind != "mcap" or rng.random() < 0.8 else rng.randrange(1, 3)]
        if kind == "mcap":
            name, data = (_mcap_mutation if rng.random() < 0.5 else _byte_mutation)(rng, source)
        elif kind in ("bag", "db3"):
            name, data = _byte_mutation(rng, source, _HEADER[kind], in_place=True)
        elif kind == "bvh":
            name, data = (_bvh_mutation if rng.random() < 0.7 else _text_mutation)(rng, source)
        elif kind == "urdf":
            name, data = (_urdf_mutation if rng.random() < 0.6 else _text_mutation)(rng, source)
        elif kind == "examples":
            name, data = (_examples_mutation if rng.random() < 0.5 else
                          _yaml_mutation if rng.random() < 0.7 else _text_mutation)(rng, source)
        else:
            name, data = (_yaml_mutation if rng.random() < 0.6 else _text_mutation)(rng, source)
        yield Mutant(kind, name, data, index, _notice(name))


def _notice(name: str) -> str | None:
    """What a run must do about mutant ``name`` (``Mutant.notice``)."""
    if name.startswith("yaml:duplicate-key"):
        return "refuse"  # the value kept would be a guess
    if name.startswith("examples:time") and not name.endswith("=1e-300"):
        return r"example \d+ \(number \d+\) at t=\S+ s skipped"  # out of range: skipped, saying so, or refused
    if name.startswith("mcap:log-time"):
        return r"damage|lost|skipped|beyond"  # a message past int64's nanoseconds: refused or counted
    return None


#: Bytes at the start left alone by byte damage: the magic that tells the file's kind (MCAP's 8, the
#: ROS 1 bag's ``#ROSBAG V2.0\n``; SQLite's 16-byte magic, its header's page size and counters
#: are damaged on purpose: that is what a broken ``.db3`` looks like).
_HEADER = {"mcap": 8, "bag": 13, "db3": 16}


#: Byte damage; bags and SQLite files locate their records by offsets (a bag's index, SQLite's pages), so
#: a shifted tail is mostly refused at open: their mutants are mostly damage in place, which reaches
#: the messages (a flipped translation, a broken header field, a bad page).
_BYTE_HOWS = ["flip", "overwrite", "zero", "delete", "duplicate", "truncate", "insert"]
_IN_PLACE_HOWS = ["flip", "flip", "flip", "overwrite", "overwrite", "zero"] + _BYTE_HOWS


def _byte_mutation(rng: random.Random, data: bytes, keep: int = 8, in_place: bool = False) -> tuple[str, bytes]:
    data = bytearray(data)
    n = len(data)
    how = rng.choice(_IN_PLACE_HOWS if in_place else _BYTE_HOWS)
    at = rng.randrange(keep, n)
    span = min(n - at, rng.choice([1, 4, 16, 64, 256, 4096]))
    if how == "flip":
        for _ in range(rng.randint(1, 16)):
            k = rng.randrange(keep, n)
            data[k] ^= 1 << rng.randrange(8)
    elif how == "overwrite":
        data[at:at + span] = bytes(rng.randrange(256) for _ in range(span))
    elif how == "zero":
        data[at:at + span] = bytes(span)
    elif how == "delete":
        del data[at:at + span]
    elif how == "duplicate":
        data[at:at] = data[at:at + span]
    elif how == "truncate":
        del data[at:]
    else:
        data[at:at] = bytes(rng.randrange(256) for _ in range(span))
    return f"bytes:{how}@{at}+{span}", bytes(data)


def _top_level_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of the top-level records of an intact MCAP file."""
    out, position = [], 8
    while position + 9 <= len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, position)
        out.append((opcode, position, position + 9 + length))
        if opcode == 0x02:
            break
        position += 9 + length
    return out


def _mcap_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    records = _top_level_records(data)
    chunks = [r for r in records if r[0] == 0x06]
    how = rng.choice(["zero-chunk", "remove-chunk", "crc", "inner-length", "top-length", "chunk-bytes", "opcode",
                      "log-time", "huge-number"])
    _, start, end = rng.choice(chunks)
    if how == "log-time":  # legal in MCAP, past what int64 nanoseconds hold
        value = rng.choice([2**63, 2**64 - 1, 2**63 + 10**9])
        return f"mcap:{how}@{start}={value}", _rewrite_chunk(rng, data, start, end, lambda inner, at: _set_log_time(inner, at, value))
    if how == "huge-number":
        evil = rng.choice([b"1e308", b"-1e308", b"1.7e308"])
        return f"mcap:{how}@{start}={evil.decode()}", _rewrite_chunk(rng, data, start, end, lambda inner, at: _huge_number(rng, inner, at, evil))
    if how == "zero-chunk":
        return f"mcap:{how}@{start}", data[:start] + bytes(end - start) + data[end:]
    if how == "remove-chunk":
        return f"mcap:{how}@{start}", data[:start] + data[end:]
    if how == "crc":
        fixed = start + 9 + 24  # uncompressed_crc follows start, end and uncompressed size
        crc = struct.unpack_from("<I", data, fixed)[0] ^ (1 << rng.randrange(32))
        return f"mcap:{how}@{start}", data[:fixed] + struct.pack("<I", crc) + data[fixed + 4:]
    if how == "inner-length":
        return f"mcap:{how}@{start}", _inner_length(rng, data, start, end)
    if how == "top-length":
        _, at, _ = rng.choice(records)
        value = rng.choice([0, 1, 2**63, 2**40, end - start + 1])
        return f"mcap:{how}@{at}", data[:at + 1] + struct.pack("<Q", value) + data[at + 9:]
    if how == "opcode":
        _, at, _ = rng.choice(records)
        return f"mcap:{how}@{at}", data[:at] + bytes([rng.choice([0, 0x10, 0x7f, 0x80, 0xff])]) + data[at + 1:]
    k = rng.randrange(start + 60, end)
    return f"mcap:{how}@{k}", data[:k] + bytes([data[k] ^ 0xff]) + data[k + 1:]


def _inner_length(rng: random.Random, data: bytes, start: int, end: int) -> bytes:
    """Re-encode one chunk with a record length inside it changed and its CRC recomputed."""
    def edit(inner: bytearray, at: int) -> None:
        struct.pack_into("<Q", inner, at + 1, rng.choice([0, 5, 21, len(inner), 2**62]))

    return _rewrite_chunk(rng, data, start, end, edit, messages_only=False)


def _set_log_time(inner: bytearray, at: int, value: int) -> None:
    struct.pack_into("<Q", inner, at + 9 + 6, value)  # after opcode, length, channel id (2) and sequence (4)


def _huge_number(rng: random.Random, inner: bytearray, at: int, evil: bytes) -> None:
    """A JSON number of the message at ``at`` replaced by ``evil``, padded with spaces to the same length."""
    length = struct.unpack_from("<Q", inner, at + 1)[0]
    body = at + 9 + 22  # channel id, sequence, log time, publish time
    found = [m for m in re.finditer(rb"-?\d+\.\d+(e[+-]?\d+)?", bytes(inner[body:at + 9 + length])) if m.end() - m.start() >= len(evil)]
    if found:
        m = rng.choice(found)
        inner[body + m.start():body + m.end()] = evil.ljust(m.end() - m.start())


def _rewrite_chunk(rng: random.Random, data: bytes, start: int, end: int, edit, messages_only: bool = True) -> bytes:
    """Re-encode one chunk with ``edit(inner, offset)`` applied to one of its records (a Message
    record when ``messages_only``) and its CRC recomputed."""
    import zstandard

    body = memoryview(data)[start + 9:end]
    first, last, size, _, name_length = struct.unpack_from("<QQQII", body, 0)
    compression = bytes(body[32:32 + name_length]).decode()
    payload = bytes(body[32 + name_length + 8:])
    inner = bytearray(zstandard.decompress(payload, size) if compression == "zstd" else payload)
    offsets, offset = [], 0
    while offset + 9 <= len(inner):
        if not messages_only or inner[offset] == 0x05:
            offsets.append(offset)
        offset += 9 + struct.unpack_from("<Q", inner, offset + 1)[0]
    if not offsets:
        return data
    edit(inner, rng.choice(offsets))
    packed = zstandard.compress(bytes(inner)) if compression == "zstd" else bytes(inner)
    name = compression.encode()
    record = struct.pack("<QQQII", first, last, len(inner), zlib.crc32(bytes(inner)), len(name)) + name
    record += struct.pack("<Q", len(packed)) + packed
    return data[:start] + struct.pack("<BQ", 0x06, len(record)) + record + data[end:]


_NUMBER = re.compile(rb"(?<![\w.])-?\d+(\.\d+)?(e[+-]?\d+)?(?![\w.])")
_EVIL_NUMBERS = [b"1e400", b"-1e400", b".nan", b".inf", b"1" + b"0" * 400, b"-1", b"0", b"99999999999999999999",
                 b"-0.0", b"1e-320", b"0x7fffffffffffffff", b"true", b"null", b"'3'"]
_EVIL_VALUES = [b"[1, 2]", b"{a: 1}", b"[]", b"{}", b"''", b"null", b"[[[[[[[[[[]]]]]]]]]]", b"x" * 70000,
                b"[" * 1200 + b"]" * 1200, b"!!python/object:os.system ls", b"2001-12-14", b"*nope", b"&a 5"]


def _text_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    lines = data.split(b"\n")
    how = rng.choice(["delete-line", "duplicate-line", "swap-lines", "indent", "bad-utf8", "truncate", "bytes"])
    k = rng.randrange(len(lines))
    if how == "delete-line":
        del lines[k]
    elif how == "duplicate-line":
        lines.insert(k, lines[k])
    elif how == "swap-lines":
        j = rng.randrange(len(lines))
        lines[k], lines[j] = lines[j], lines[k]
    elif how == "indent":
        lines[k] = b" " * rng.choice([1, 2, 3, 7]) + lines[k]
    elif how == "bad-utf8":
        at = rng.randrange(len(lines[k]) + 1)
        lines[k] = lines[k][:at] + rng.choice([b"\xff", b"\xc3", b"\xe9", b"\x00", b"\xed\xa0\x80"]) + lines[k][at:]
    elif how == "truncate":
        return f"text:{how}", data[: rng.randrange(len(data))]
    else:
        return _byte_mutation(rng, data)
    return f"text:{how}@{k}", b"\n".join(lines)


def _yaml_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    how = rng.choice(["number", "number", "value", "value", "bomb", "anchor", "duplicate-key", "duplicate-key", "huge-name",
                      "huge-key"])
    if how == "number":
        found = list(_NUMBER.finditer(data))
        match = rng.choice(found)
        evil = rng.choice(_EVIL_NUMBERS + _EVIL_VALUES[:6])
        return f"yaml:number@{match.start()}", data[:match.start()] + evil + data[match.end():]
    values = [m for m in re.finditer(rb"(?m)^( *)([\w/]+): (\S.*)$", data)]
    match = rng.choice(values)
    start, end = match.span(3)
    if how == "duplicate-key":  # the same key again in the same mapping, with another line's value
        other = rng.choice(values).group(3)
        line = match.group(1) + match.group(2) + b": " + other
        return f"yaml:duplicate-key@{start}", data[:match.end()] + b"\n" + line + data[match.end():]
    if how == "huge-name":  # a value (a name, mostly) 60,000 or 100,000 characters long
        size = rng.choice([HUGE_YAML, HUGE])
        return f"yaml:huge-name@{start}+{size}", data[:start] + b"N" * size + data[end:]
    if how == "huge-key":  # a key that long, written as an explicit key (plain keys stop at 1,024 characters)
        indent = match.group(1)
        key = indent + b"? " + b"K" * rng.choice([HUGE_YAML, HUGE]) + b"\n" + indent + b": "
        return f"yaml:huge-key@{match.start()}", data[:match.start()] + key + data[start:]
    if how == "value":
        evil = rng.choice(_EVIL_VALUES + _EVIL_NUMBERS[:4])
        return f"yaml:value@{start}", data[:start] + evil + data[end:]
    if how == "bomb":
        bomb = b"".join(b"b%d: &b%d [%s]\n" % (i, i, b", ".join([b"*b%d" % (i - 1)] * 9)) for i in range(1, 9))
        head = b"b0: &b0 [lol, lol, lol]\n" + bomb
        indent = match.group(1)
        if indent:  # the bomb's anchors must be defined first, at the top level
            return "yaml:bomb-nested", head + data[:start] + b"*b8" + data[end:]
        return "yaml:bomb", head + data[:start] + b"*b8" + data[end:]
    return f"yaml:anchor@{start}", data[:start] + b"&x " + data[start:end] + b"\nextra_alias: *x" + data[end:]


_BVH_NUMBER = re.compile(rb"(?<![\w.+-])[-+]?\d+(\.\d+)?(e[+-]?\d+)?(?![\w.])")
_EVIL_BVH_NUMBERS = [b"1e400", b"-1e400", b"nan", b"inf", b"-inf", b"1e308", b"-1e308", b"1e30", b"0", b"-0",
                     b"1e-320", b"x", b"", b"1,5", b"0x10", b"1" + b"0" * 400]
_EVIL_FRAME_TIMES = [b"0", b"-1", b"nan", b"inf", b"1e300", b"1e-300", b"x", b""]


def _bvh_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """BVH-aware damage: a number, a CHANNELS line, a brace, the frame count or time, a joint name, a line."""
    head, _, motion = data.partition(b"MOTION")
    how = rng.choice(["number", "number", "motion-number", "channels", "brace", "frames", "name", "hierarchy-line",
                      "motion-line"])
    if how in ("number", "motion-number"):  # offsets (hierarchy) or channel values (motion)
        start = 0 if how == "number" else len(head)
        found = list(_BVH_NUMBER.finditer(data, start, len(head) if how == "number" else len(data)))
        match = rng.choice(found)
        return f"bvh:{how}@{match.start()}", data[:match.start()] + rng.choice(_EVIL_BVH_NUMBERS) + data[match.end():]
    lines = data.split(b"\n")
    in_head = [k for k, line in enumerate(lines) if k < head.count(b"\n")]
    if how == "channels":
        k = rng.choice([k for k in in_head if lines[k].strip().startswith(b"CHANNELS")])
        words = lines[k].split()
        count = int(words[1])
        change = rng.choice(["count", "drop", "add", "bogus"])
        if change == "count":
            words[1] = str(rng.choice([count - 1, count + 1, 0, -1, 999999999, 2**40])).encode()
        elif change == "drop":
            del words[-1]
        elif change == "add":
            words.append(b"Zrotation")
        else:
            words[rng.randrange(2, len(words))] = rng.choice([b"Wrotation", b"Xscale", b"rotation", b"X"])
        lines[k] = lines[k][: len(lines[k]) - len(lines[k].lstrip())] + b" ".join(words)
        return f"bvh:channels-{change}@{k}", b"\n".join(lines)
    if how == "brace":
        braces = [k for k in in_head if lines[k].strip() in (b"{", b"}")]
        k = rng.choice(braces)
        change = rng.choice(["delete", "duplicate", "flip"])
        if change == "delete":
            del lines[k]
        elif change == "duplicate":
            lines.insert(k, lines[k])
        else:
            lines[k] = lines[k].replace(b"{", b"}") if b"{" in lines[k] else lines[k].replace(b"}", b"{")
        return f"bvh:brace-{change}@{k}", b"\n".join(lines)
    if how == "frames":
        if rng.random() < 0.5:
            k = next(k for k, line in enumerate(lines) if line.startswith(b"Frames:"))
            frames = int(lines[k].split()[1])
            lines[k] = b"Frames: " + str(rng.choice([0, frames - 1, frames + 1, -1, 10**12, 2**64])).encode()
        else:
            k = next(k for k, line in enumerate(lines) if line.startswith(b"Frame Time:"))
            lines[k] = b"Frame Time: " + rng.choice(_EVIL_FRAME_TIMES)
        return f"bvh:frames@{k}", b"\n".join(lines)
    if how == "name":
        joints = [k for k in in_head if lines[k].strip().split()[:1] in ([b"JOINT"], [b"ROOT"])]
        k = rng.choice(joints)
        other = lines[rng.choice(joints)].split()[-1]
        new = rng.choice([other, b"", b"x" * 5000, b"x" * HUGE, b"Left:Arm", b"RightHand RightHand", b"\xff\xfe"])
        lines[k] = lines[k].split()[0] + b" " + new
        return f"bvh:name@{k}", b"\n".join(lines)
    if how == "hierarchy-line":
        k = rng.choice(in_head)
    else:
        k = rng.randrange(len(in_head), len(lines))
    if rng.random() < 0.7:
        del lines[k]
    else:
        lines.insert(k, lines[k])
    return f"bvh:{how}@{k}", b"\n".join(lines)


_URDF_ATTRIBUTE = re.compile(rb'(xyz|rpy|lower|upper|effort|velocity|name|link|type)="([^"]*)"')
_EVIL_URDF = {
    b"xyz": [b"nan 0 0", b"inf 0 0", b"1 0", b"0 0 0 0", b"0 0 0", b"a b c", b"1e400 0 0", b""],
    b"rpy": [b"nan 0 0", b"1 2", b"1e308 1e308 1e308", b""],
    b"lower": [b"nan", b"inf", b"10", b"-1e400", b"x", b""],
    b"upper": [b"nan", b"-inf", b"-10", b"1e400", b""],
    b"effort": [b"-1", b"nan"], b"velocity": [b"-1", b"nan", b"0"],
    b"name": [b"/j1", b"/wam1", b"/wam_base", b"", b"x" * 5000, b"x" * HUGE],
    b"link": [b"/wam7", b"/wam1", b"/wam_base", b"missing"],
    b"type": [b"fixed", b"continuous", b"prismatic", b"floating", b"planar", b"bogus"],
}


def _urdf_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    found = list(_URDF_ATTRIBUTE.finditer(data))
    match = rng.choice(found)
    attribute = match.group(1)
    evil = rng.choice(_EVIL_URDF[attribute])
    start, end = match.span(2)
    return f"urdf:{attribute.decode()}@{start}", data[:start] + evil + data[end:]


_EVIL_TIMES = [b"1.0e+10", b"9223372036854775807", b"9.3e18", b"1e308", b"-1", b"-0.5", b"36000", b".nan", b".inf",
               b"30.5", b"1e-300"]


def _examples_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """An example's time out of range or not a time, a joint named twice or 60,000 characters long."""
    times = list(re.finditer(rb"(?m)^  - t: (\S+)$", data))
    how = rng.choice(["time", "time", "time", "joint-twice", "joint-name"])
    if how == "time":
        match = rng.choice(times)
        evil = rng.choice(_EVIL_TIMES)
        return f"examples:time@{match.start(1)}={evil.decode()}", data[:match.start(1)] + evil + data[match.end(1):]
    joints = list(re.finditer(rb"(?m)^      (/j\d): (\S+)$", data))
    match = rng.choice(joints)
    if how == "joint-twice":
        return f"yaml:duplicate-key@{match.start()}", data[:match.end()] + b"\n      " + match.group(1) + b": 0.3" + data[match.end():]
    return f"examples:joint-name@{match.start(1)}", data[:match.start(1)] + b"/j" + b"J" * HUGE_YAML + data[match.end(1):]


def failure_of(mutant: Mutant, code: object, err: str, raw_warnings: int = 0, out: str = "") -> str | None:
    """Why a run of ``mutant`` failed (None: it did not): "traceback", "other exit" (another code, or
    exit 2 without one ``error:`` line), "long line" (a stderr line of ``LINE_BOUND`` characters or
    more), "raw warning" (a Python warning shown, or ``raw_warnings`` caught in-process) or "silent
    loss" (exit 0 where ``mutant.notice`` asks for a refusal, or for words that say what was left
    out, found on stderr or in the report on stdout ``out``: a warning line, a table's note)."""
    if "Traceback" in err:
        return "traceback"
    if not outcome_is_clean(code, err):
        return "other exit"
    if any(len(line) >= LINE_BOUND for line in err.splitlines()):
        return "long line"
    if raw_warnings or RAW_WARNING.search(err):
        return "raw warning"
    if mutant.notice is not None and code in (0, None):
        said = " ".join(re.sub(r"[│┃]", " ", err + "\n" + out).split())  # a table cell's text read across its lines
        if mutant.notice == "refuse" or not re.search(mutant.notice, said):
            return "silent loss"
    return None


#: A Python warning as ``warnings.showwarning`` prints it: ``file.py:12: RuntimeWarning: ...``.
RAW_WARNING = re.compile(r"(?m):\d+: [A-Z]\w*Warning: ")


def outcome_is_clean(code: object, err: str) -> bool:
    """A run that is not a failure: exit 0, or exit 2 with exactly one line ``error: ...`` on stderr."""
    if code in (0, None):
        return "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error: ")]
    return code == 2 and len(errors) == 1 and lines[-1].startswith("error: ") and "Traceback" not in err


def partial_files(folder: Path) -> list[Path]:
    """Partial outputs left anywhere under ``folder``."""
    return sorted(p for p in folder.rglob("*") if p.name.endswith(".partial") or ".partial" in p.name)
