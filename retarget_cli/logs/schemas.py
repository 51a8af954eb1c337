"""Schema names and texts of the session streams (CONVENTIONS section 4); no I/O.

JSON schemas are the Foxglove SDK's ``foxglove.FrameTransforms`` and ``foxglove.JointStates``
(jsonschema encoding, json messages). ROS 2 schema texts are the ``.msg`` file followed by each
dependency after a line of 80 ``=`` and ``MSG: pkg/Type`` (the form ros2 bag recorders store).
"""

from __future__ import annotations

import json

FRAME_TRANSFORMS = "foxglove.FrameTransforms"
FRAME_TRANSFORM = "foxglove.FrameTransform"  # one transform per message (read, never written)
JOINT_STATES = "foxglove.JointStates"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
JOINT_STATE = "sensor_msgs/msg/JointState"
#: The Foxglove schema as a ROS 2 message (ros-foxglove-msgs): ``transforms[]`` of ``timestamp,
#: parent_frame_id, child_frame_id, translation, rotation``; CDR, or JSON with FrameTransforms' fields.
FOXGLOVE_ROS2_TRANSFORMS = "foxglove_msgs/msg/FrameTransforms"

#: Schema names that can carry a skeleton / joint states, by the reader's decoder kind.
SKELETON_SCHEMAS = {FRAME_TRANSFORMS: "json", FRAME_TRANSFORM: "json", TF_MESSAGE: "ros2msg", FOXGLOVE_ROS2_TRANSFORMS: "ros2msg"}
JOINT_SCHEMAS = {JOINT_STATES: "json", JOINT_STATE: "ros2msg"}
# Schema names seen in the wild for the same layouts (ROS 1 style, without "/msg/").
SCHEMA_ALIASES = {
    "tf2_msgs/TFMessage": TF_MESSAGE,
    "tf/tfMessage": TF_MESSAGE,  # tf before ROS Hydro: the same definition (``geometry_msgs/TransformStamped[] transforms``)
    "tf/msg/tfMessage": TF_MESSAGE,
    "sensor_msgs/JointState": JOINT_STATE,
    "foxglove_msgs/FrameTransforms": FOXGLOVE_ROS2_TRANSFORMS,
}

#: Frame the skeleton's transforms hang from (openni_tracker's name; used for both encodings).
SENSOR_FRAME = "openni_depth_frame"
#: openni_tracker suffixes joint frames with the tracked user's id.
DEFAULT_USER = 1

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _xyz(title: str, description: str, names: str) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {axis: {"type": "number"} for axis in names},
    }


FRAME_TRANSFORMS_JSONSCHEMA: bytes = json.dumps(
    {
        "title": FRAME_TRANSFORMS,
        "description": "An array of FrameTransform messages",
        "type": "object",
        "properties": {
            "transforms": {
                "type": "array",
                "items": {
                    "title": "foxglove.FrameTransform",
                    "type": "object",
                    "properties": {
                        "timestamp": {**_TIME, "description": "Timestamp of transform"},
                        "parent_frame_id": {"type": "string"},
                        "child_frame_id": {"type": "string"},
                        "translation": _xyz("foxglove.Vector3", "Translation (metres)", "xyz"),
                        "rotation": _xyz("foxglove.Quaternion", "Rotation", "xyzw"),
                    },
                },
            }
        },
    },
    indent=2,
).encode()

JOINT_STATES_JSONSCHEMA: bytes = json.dumps(
    {
        "title": JOINT_STATES,
        "description": "The state of a set of joints at a given time.",
        "type": "object",
        "properties": {
            "timestamp": {**_TIME, "description": "Timestamp of the joint states"},
            "joints": {
                "type": "array",
                "items": {
                    "title": "foxglove.JointState",
                    "type": "object",
                    "properties": {
                        "name": {"type": "string"},
                        "position": {"type": "number"},
                        "velocity": {"type": "number"},
                        "acceleration": {"type": "number"},
                        "effort": {"type": "number"},
                    },
                    "required": ["name"],
                },
            },
        },
        "required": ["timestamp", "joints"],
    },
    indent=2,
).encode()

_SEP = "=" * 80

HEADER_DEPS = f"""{_SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

TF_MESSAGE_MSGDEF = f"""geometry_msgs/TransformStamped[] transforms
{_SEP}
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform
{HEADER_DEPS}{_SEP}
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation
{_SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
{_SEP}
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""

JOINT_STATE_MSGDEF = f"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{HEADER_DEPS}"""
