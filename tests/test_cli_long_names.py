"""Error text is bounded (``errors.clipped``, ``errors.short_repr``): a 100,000-character name in any
input a user hands the tool is quoted shortened, so the error stays one readable line.

One input of each kind with one name made 100,000 characters long (60,000 in YAML, whose values are
capped at 65,536 characters, and 100,000 there too), each run through the command line: every line
on stderr must be shorter than ``BOUND`` and the run must exit 2. Only the bound and the exit code
are asserted (the wording belongs to each reader's own tests).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cli_run import run_cli
from fuzz_corpus import build_base

LONG = 100_000
BOUND = 1_000


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return build_base(tmp_path_factory.mktemp("long_base"))


def _mcap_renamed(source: Path, target: Path, topic: str | None = None, frame: tuple[str, str] | None = None) -> Path:
    """``source`` rewritten record by record with every topic renamed ``topic + old name`` and no
    schema the reader knows (so it names the topics it found), or one frame name replaced in every message."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(source, "rb") as stream, open(target, "wb") as out:
        reader = make_reader(stream)
        writer = Writer(out)
        writer.start()
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                name = schema.name if topic is None else "x.Unknown" + schema.name
                schemas[schema.id] = writer.register_schema(name, schema.encoding, schema.data)
            if channel.id not in channels:
                name = channel.topic if topic is None else topic + channel.topic
                channels[channel.id] = writer.register_channel(name, channel.message_encoding, schemas[schema.id])
            data = message.data
            if frame is not None:
                data = data.replace(f'"{frame[0]}"'.encode(), f'"{frame[1]}"'.encode())
            writer.add_message(channels[channel.id], log_time=message.log_time, publish_time=message.publish_time,
                               data=data)
        writer.finish()
    return target


def _bag_renamed(target: Path, kind: str, old: str, new: str) -> Path:
    from test_logs_bags import write_bag
    from test_logs_realistic import openni_stream, skeleton_of, truth

    messages, firsts = openni_stream(skeleton_of(truth(30)), seed=7)
    messages = [(t, [(parent, new if child.startswith(old) else child, p) for parent, child, p in frames])
                for t, frames in messages]
    write_bag(target, messages, [(int(firsts[5]) + 1_000_000, {"/j1": 3.6, "/j2": 0.5})], kind)
    return next(target.glob("*.db3")) if kind == "rosbag2" else target


def _cases(base, folder: Path) -> dict[str, list[str]]:
    long = "N" * LONG
    out = folder / "out"
    out.mkdir(exist_ok=True)
    yaml_long = "K" * 60_000
    config_text = base.config.read_text()
    urdf = base.urdf.read_text().replace('name="/j2"', f'name="/j2{long}"')
    (folder / "long.urdf").write_text(urdf)
    (folder / "urdf_config.yaml").write_text(config_text.replace(str(base.urdf), str(folder / "long.urdf")))
    # joints are found by structure, not names (logs/rig.py): a chain that is no human body is refused,
    # listing its joints, one of them named with 100,000 characters
    chain = Path(__file__).parent / "data" / "world" / "bvh" / "fairmotion_sinusoidal_chain.bvh"
    (folder / "clip.bvh").write_text(chain.read_text().replace("JOINT child2", "JOINT child2" + long))
    # YAML's plain keys stop at 1,024 characters: a longer one is written as an explicit key (``? KEY``)
    (folder / "examples.yaml").write_text(f"examples:\n  - t: 1.0\n    joints:\n      ? /j1{yaml_long}\n      : 0.1\n")
    (folder / "key_config.yaml").write_text(config_text + f"? {yaml_long}\n: 1\n")
    (folder / "key100k_config.yaml").write_text(config_text + f"? {long}\n: 1\n")
    (folder / "model.yaml").write_text(base.model.read_text() + f"? {yaml_long}\n: 1\n")
    (folder / "dup_model.yaml").write_text(base.model.read_text() + f"? {yaml_long}\n: 1\n? {yaml_long}\n: 2\n")
    (folder / "grid.yaml").write_text(f"methods:\n  ? {yaml_long}\n  : {{}}\n")
    (folder / "params.yaml").write_text(f"time:\n  ? {yaml_long}\n  : 1.0\n")
    session = str(base.session)
    return {
        "bvh joint name": ["inspect", str(folder / "clip.bvh")],
        "urdf joint name": ["inspect", session, "--config", str(folder / "urdf_config.yaml")],
        "mcap topic name": ["train", str(_mcap_renamed(base.session, folder / "topic.mcap", topic="/" + long)),
                            "--out", str(out / "m.yaml")],
        "mcap frame name": ["train", str(_mcap_renamed(base.session, folder / "frame.mcap",
                                                       frame=("right_elbow", "right_elbow" + long))),
                            "--out", str(out / "m.yaml")],
        "bag frame name": ["train", str(_bag_renamed(folder / "long.bag", "bag", "right_elbow", "right_elbow" + long)),
                           "--out", str(out / "m.yaml")],
        "db3 frame name": ["train", str(_bag_renamed(folder / "long_rosbag2", "rosbag2", "right_elbow", "right_elbow" + long)),
                           "--out", str(out / "m.yaml")],
        "examples joint name": ["train", session, "--examples", str(folder / "examples.yaml"), "--out", str(out / "m.yaml")],
        "config key": ["inspect", session, "--config", str(folder / "key_config.yaml")],
        "config key of 100,000": ["inspect", session, "--config", str(folder / "key100k_config.yaml")],
        "model key": ["replay", session, "--model", str(folder / "model.yaml"), "--out", str(out / "r.rrd")],
        "model key twice": ["replay", session, "--model", str(folder / "dup_model.yaml"), "--out", str(out / "r.rrd")],
        "grid method name": ["sweep", session, "--grid", str(folder / "grid.yaml"), "--out", str(out / "r.parquet")],
        "params key": ["study", "--params", str(folder / "params.yaml"), "--out", str(out / "s.rrd")],
        "config name": ["inspect", session, "--config", long],
        "output name": ["train", session, "--out", str(out / (long[:200] + ".json"))],
    }


def test_every_reader_and_config_quotes_a_100000_character_name_shortened(base, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "200")
    monkeypatch.chdir(tmp_path)
    failures = []
    for what, args in _cases(base, tmp_path).items():
        code, _out, err = run_cli(monkeypatch, capsys, *args)
        longest = max((len(line) for line in err.splitlines()), default=0)
        if code != 2 or longest >= BOUND:
            last = re.sub(r"(.)\1{50,}", lambda m: f"{m.group(1)}*{len(m.group(0))}", err.strip().splitlines()[-1] if err.strip() else "")
            failures.append(f"{what}: exit {code}, longest stderr line {longest}: {last[:300]}")
    assert not failures, "\n".join(failures)
