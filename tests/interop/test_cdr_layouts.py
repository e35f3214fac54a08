"""The CDR bytes testbed.interop.cdr lays out equal what an independent encoder (mcap-ros2-support's,
from the same .msg definitions) makes of the decoded message: every type, padding included."""

from __future__ import annotations

from pathlib import Path

import pytest

from testbed.interop.msgdefs import definition

pytestmark = pytest.mark.slow


def plain(value):
    """A rosbags message as the dicts and lists the reference encoder takes."""
    import dataclasses

    import numpy as np

    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.name != "__msgtype__"}
    if isinstance(value, np.ndarray):
        return value.tobytes() if value.dtype == np.uint8 else value.tolist()
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def test_every_message_of_a_run_is_encoded_as_the_reference_encoder_encodes_it(scene_run):
    from mcap_ros2._dynamic import serialize_dynamic
    from rosbags.highlevel import AnyReader

    encoders, seen = {}, set()
    with AnyReader([Path(scene_run.directory / "run.mcap")]) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic in seen and not connection.topic.startswith("/robot_0"):
                continue   # one message per topic, every message of one robot
            seen.add(connection.topic)
            kind = connection.msgtype
            if kind not in encoders:
                encoders[kind] = serialize_dynamic(kind, definition(kind))[kind]
            message = reader.deserialize(raw, kind)
            assert encoders[kind](plain(message)) == bytes(raw), connection.topic
    assert len(encoders) == 8


def test_a_definition_lists_each_dependency_once_after_its_own_text():
    text = definition("visualization_msgs/msg/MarkerArray")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers[0] == "MSG: visualization_msgs/Marker" and len(headers) == len(set(headers))
    assert {"MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: sensor_msgs/CompressedImage",
            "MSG: visualization_msgs/MeshFile"} <= set(headers)
    assert text.count("=" * 80) == len(headers)
