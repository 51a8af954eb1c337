"""URDF validation once (robot.check_urdf), shared by inspect, train and replay: one crash class per test.

Each case edits HERB's bundled URDF in one place, as the fuzzer of issue 11 did. Before the check,
these gave: an endless loop with growing memory (a chain that cycles without reaching the base),
a numpy broadcasting ValueError (2- or 4-component axes), NaN kinematics with no note (NaN/inf
origins), silent acceptance (duplicate names), and a URDF that train refused while replay drew it
(a fixed arm joint). Now each is one line naming the URDF and the joint or link, from every entry.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from cli_run import run_cli
from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.robot import check_urdf, joint_limits, load_robot

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "herb_unnatural.mcap"


def _bad_config(tmp_path: Path, edit) -> tuple[Path, Path]:
    """(config path, URDF path): HERB's config pointing at a copy of its URDF changed by ``edit(text)``."""
    herb = load_robot_config("herb")
    urdf = tmp_path / "edited.urdf"
    text = herb.urdf.read_text()
    edited = edit(text)
    assert edited != text, "the edit must change the URDF"
    urdf.write_text(edited)
    raw = yaml.safe_load(herb.path.read_text())
    raw["urdf"] = str(urdf)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path, urdf


def _sub(pattern: str, replacement: str):
    return lambda text: re.sub(pattern, replacement, text, count=1)


def _add_link(text: str) -> str:
    return text.replace("</robot>", '  <link name="/wam3"/>\n</robot>')


# (edit, the whole one-line message, by hand from the edit and herb.yaml: <urdf> is the edited URDF's
# path, <config> the config's). HERB's URDF: links /wam_base, /wam1 .. /wam7, /wam_tool in this order,
# joints /j1 .. /j7 (revolute, /jk from /wam{k-1} to /wamk) and the fixed /wam_tool_plate; herb.yaml's
# chain runs from base_link /wam_base to end_effector_link /wam7.
CASES = {
    # /j1 hangs /wam1 below /wam3: /wam1 -> /wam2 -> /wam3 -> /wam1 never reaches /wam_base
    "cycle": (_sub(r'<parent link="/wam_base"/>', '<parent link="/wam3"/>'),
              "<urdf>: the chain up from end_effector_link '/wam7' loops back to link '/wam3' (through joint "
              "'/j1') without reaching base_link '/wam_base'"),
    "axis with 2 components": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>'),
                               "<urdf>: joint '/j1' <axis xyz> is '0 1': it needs 3 numbers, not 2"),
    "axis with 4 components": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="0 0 1 0"/>'),
                               "<urdf>: joint '/j1' <axis xyz> is '0 0 1 0': it needs 3 numbers, not 4"),
    "axis not numbers": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="0 0 z"/>'),
                         "<urdf>: joint '/j1' <axis xyz> is '0 0 z': not numbers"),
    # a long attribute is quoted to its first 60 characters and its length
    "axis of 100 letters": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="' + "z" * 100 + '"/>'),
                            "<urdf>: joint '/j1' <axis xyz> is '" + "z" * 60 + "... (100 characters)': not numbers"),
    "axis of 50 numbers": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="' + "0 " * 49 + '0"/>'),
                           "<urdf>: joint '/j1' <axis xyz> is '" + "0 " * 30 + "... (99 characters)': it needs 3 "
                           "numbers, not 50"),
    "zero axis": (_sub(r'<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'),
                  "<urdf>: joint '/j1' has axis [0.0, 0.0, 0.0]; it needs a non-zero direction"),
    "NaN origin": (_sub(r'xyz="0.22 0.14 0.346"', 'xyz="0.22 nan 0.346"'),
                   "<urdf>: joint '/j1' <origin xyz> is '0.22 nan 0.346': its components must be finite"),
    "infinite rpy": (_sub(r'(?s)(<joint name="/j3".*?rpy=")[^"]*"', r'\g<1>0 inf 0"'),
                     "<urdf>: joint '/j3' <origin rpy> is '0 inf 0': its components must be finite"),
    "NaN visual origin": (_sub(r'<origin xyz="0 0 -0.05"', '<origin xyz="0 0 nan"'),
                          "<urdf>: link '/wam1' visual 0 <origin xyz> is '0 0 nan': its components must be finite"),
    "duplicate joint": (_sub(r'name="/j7"', 'name="/j6"'),
                        "<urdf>: joint '/j6' is defined twice; joint names must be unique"),
    "duplicate link": (_add_link, "<urdf>: link '/wam3' is defined twice; link names must be unique"),
    "unnamed link": (_sub(r'<link name="/wam3">', '<link>'), "<urdf>: <link> number 3 has no name"),
    "fixed arm joint": (_sub(r'(<joint name="/j4" type=)"revolute"', r'\1"fixed"'),
                        "<config>: arm joint '/j4' is 'fixed' in <urdf>; arm joints must be movable "
                        "(revolute, continuous, prismatic)"),
    "floating arm joint": (_sub(r'(<joint name="/j4" type=)"revolute"', r'\1"floating"'),
                           "<urdf>: joint '/j4' has type 'floating'; supported: revolute, continuous, prismatic, fixed"),
    "joint without type": (_sub(r'(<joint name="/j2") type="revolute"', r'\1'), "<urdf>: joint '/j2' has no type"),
    "joint without parent": (_sub(r'<parent link="/wam1"/>', ''), "<urdf>: joint '/j2' has no <parent link=...>"),
    "link with two parents": (_sub(r'<child link="/wam2"/>', '<child link="/wam1"/>'),
                              "<urdf>: link '/wam1' is the child of two joints ('/j1' and '/j2'); a URDF is a tree"),
    "box with 2 sizes": (_sub(r'<box size="0.24 0.24 0.346"/>', '<box size="0.24 0.24"/>'),
                         "<urdf>: link '/wam_base' visual 0 <box size> is '0.24 0.24': it needs 3 finite numbers >= 0"),
    "negative cylinder radius": (_sub(r'radius="0.09"', 'radius="-0.09"'),
                                 "<urdf>: link '/wam1' visual 0 <cylinder radius> is '-0.09': it needs 1 finite "
                                 "number >= 0"),
    "mesh scale with 2 numbers": (_sub(r'<cylinder radius="0.09" length="0.10"/>',
                                       '<mesh filename="m.stl" scale="1 2"/>'),
                                  "<urdf>: link '/wam1' visual 0 <mesh scale> is '1 2': it needs 1 or 3 finite numbers"),
    "mesh without filename": (_sub(r'<cylinder radius="0.09" length="0.10"/>', '<mesh/>'),
                              "<urdf>: link '/wam1' visual 0 <mesh> has no filename"),
    "undefined child link": (_sub(r'<child link="/wam7"/>', '<child link="/wam8"/>'),
                             "<urdf>: joint '/j7': child link '/wam8' is not defined (no <link name='/wam8'>)"),
    "root element not robot": (lambda text: text.replace("<robot name=", "<model name=").replace("</robot>", "</model>"),
                               "<urdf>: URDF does not parse (root element is <model>, not <robot>)"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_broken_urdf_is_the_same_one_line_error_from_every_loader(tmp_path, case):
    """check_urdf (inspect, train), joint_limits and load_robot (replay) refuse alike, in one line,
    the whole of which is the table's."""
    edit, message = CASES[case]
    config_path, urdf = _bad_config(tmp_path, edit)
    config = load_robot_config(config_path)
    messages = []
    for load in (check_urdf, joint_limits, load_robot):
        with pytest.raises(RetargetError) as caught:
            load(config)
        messages.append(str(caught.value))
    assert messages == [message.replace("<urdf>", str(urdf)).replace("<config>", str(config_path))] * 3


def test_a_valid_urdf_passes_and_its_limits_and_chain_are_the_files(tmp_path):
    """The bundled HERB URDF: chain /j1../j7 in order, limits as written in the file (Barrett's)."""
    check = check_urdf(load_robot_config("herb"))
    assert check.chain == tuple(f"/j{i}" for i in range(1, 8))
    expected = np.array([[np.pi - 2.6, np.pi + 2.6], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1],
                         [-4.76, 1.24], [-1.6, 1.6], [-3.0, 3.0]])
    np.testing.assert_allclose(check.limits, expected, atol=1e-12)


def test_transmission_joint_elements_are_not_taken_for_duplicate_joints(tmp_path):
    """Makers' URDFs carry <transmission><joint name=.../></transmission>: not a second definition."""
    transmission = ('  <transmission name="t1"><type>SimpleTransmission</type>'
                    '<joint name="/j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
                    '<actuator name="m1"/></transmission>\n</robot>')
    config_path, _ = _bad_config(tmp_path, lambda text: text.replace("</robot>", transmission))
    assert check_urdf(load_robot_config(config_path)).chain[0] == "/j1"


def _run(monkeypatch, capsys, *args) -> tuple[int, str]:
    code, _out, err = run_cli(monkeypatch, capsys, *args)
    return code, err


@pytest.mark.parametrize("case", ["cycle", "fixed arm joint"])
def test_inspect_train_and_replay_refuse_a_broken_urdf_with_the_same_line(tmp_path, monkeypatch, capsys, case):
    """Before: inspect and train read only the limits and accepted the cycle (replay looped forever);
    train refused the fixed arm joint while replay drew it. Now all three exit 2 with one equal line."""
    if not SAMPLE.is_file():
        pytest.skip("bundled sample log missing")
    config_path, urdf = _bad_config(tmp_path, CASES[case][0])
    lines = []
    for command in (["inspect", SAMPLE], ["train", SAMPLE, "--out", tmp_path / "model.yaml"],
                    ["replay", SAMPLE, "--out", tmp_path / "run.rrd"]):
        code, err = _run(monkeypatch, capsys, *command, "--config", config_path)
        assert code == 2 and err.count("\n") == 1 and err.startswith("error: "), (command[0], err)
        lines.append(err)
    assert len(set(lines)) == 1 and str(urdf) in lines[0], lines
    assert not (tmp_path / "model.yaml").exists() and not (tmp_path / "run.rrd").exists()


def test_an_edited_urdf_is_checked_again(tmp_path):
    """The check is done once per file state: editing the URDF after a passing check is seen."""
    import os

    config_path, urdf = _bad_config(tmp_path, lambda text: text + "\n")
    config = load_robot_config(config_path)
    assert check_urdf(config).chain[-1] == "/j7"
    before = os.stat(urdf).st_mtime_ns
    urdf.write_text(urdf.read_text().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', 1))
    os.utime(urdf, ns=(before + 1_000_000_000, before + 1_000_000_000))  # a later modification time
    with pytest.raises(RetargetError, match="needs 3 numbers, not 2"):
        check_urdf(config)
    limits = check_urdf(load_robot_config("herb")).limits
    limits[:] = 0.0  # a caller's change to its copy does not reach the next caller
    assert check_urdf(load_robot_config("herb")).limits[1, 1] == 2.0
