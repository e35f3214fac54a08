"""Reading run.mcap with rosbags, a reader that shares no code with the writer."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np


def read_mcap(path, only=None) -> tuple[dict, dict]:
    """({topic: [(log time ns, message), ...]}, {topic: message count in the file's index or scan});
    ``only``: the topics to deserialize (default all)."""
    from rosbags.highlevel import AnyReader

    messages = defaultdict(list)
    with AnyReader([Path(path)]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        chosen = [c for c in reader.connections if only is None or c.topic in only]
        for connection, timestamp, raw in reader.messages(connections=chosen):
            messages[connection.topic].append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return dict(messages), counts


def yaw(q) -> float:
    return 2.0 * np.arctan2(q.z, q.w)


def wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
