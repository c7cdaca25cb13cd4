"""JSON schemas of the MCAP channels the studio writes.

Joint angles use Foxglove's ``foxglove.JointStates`` and fingertip frames Foxglove's
``foxglove.FrameTransforms`` (JSON encoding), so Foxglove shows them without plug-ins.
Raw glove samples use a schema of ours, ``studio.GloveSamples``.
"""

from __future__ import annotations

import json

TIMESTAMP = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0},
    },
}

JOINT_STATES = {
    "title": "foxglove.JointStates",
    "description": "The state of a set of joints at a given time",
    "type": "object",
    "properties": {
        "timestamp": TIMESTAMP,
        "joints": {
            "type": "array",
            "items": {
                "type": "object",
                "title": "foxglove.JointState",
                "properties": {
                    "name": {"type": "string"},
                    "position": {"type": "number", "description": "Joint position [rad]"},
                },
            },
        },
        "sample_time": {"type": "number", "description": "Exact sample time [s] (studio)"},
    },
}

VECTOR3 = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z")},
}
QUATERNION = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
}
FRAME_TRANSFORMS = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "title": "foxglove.FrameTransform",
                "type": "object",
                "properties": {
                    "timestamp": TIMESTAMP,
                    "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"},
                    "translation": VECTOR3,
                    "rotation": QUATERNION,
                },
            },
        }
    },
}

GLOVE_SAMPLES = {
    "title": "studio.GloveSamples",
    "description": "One sample of raw glove channels, in the order of the 'sensor_names' metadata",
    "type": "object",
    "properties": {
        "timestamp": TIMESTAMP,
        "sample_time": {"type": "number", "description": "Exact sample time [s]"},
        "values": {"type": "array", "items": {"type": "number"}},
    },
}

SCHEMAS = {
    "foxglove.JointStates": JOINT_STATES,
    "foxglove.FrameTransforms": FRAME_TRANSFORMS,
    "studio.GloveSamples": GLOVE_SAMPLES,
}

TOPIC_JOINTS = "/hand/joint_states"
TOPIC_FRAMES = "/tf"
TOPIC_GLOVE = "/glove/raw"
FORMAT_VERSION = "1"


def schema_bytes(name: str) -> bytes:
    return json.dumps(SCHEMAS[name], sort_keys=True).encode()
