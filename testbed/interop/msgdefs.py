"""The ROS 2 message definitions an MCAP file carries as its schemas, from the standard ``.msg``
files shipped as package data in ``testbed/interop/msg/<package>/<Name>.msg``.

The files are copied unchanged from ROS 2's ``common_interfaces``, ``rcl_interfaces`` and
``rosgraph_msgs`` (Apache-2.0; the Kilted release, whose ``visualization_msgs/Marker`` carries the
texture and mesh fields Jazzy added). A reader (Foxglove, rosbags, ``ros2 bag``) decodes the
messages from these texts alone: no ROS installation is needed to write or to read the files.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
                        "uint32", "int64", "uint64", "string", "wstring"})


def _short(name: str) -> tuple[str, str]:
    """('pkg', 'Name') of ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = name.split("/")
    return parts[0], parts[-1]


@lru_cache(maxsize=None)
def text(name: str) -> str:
    """The ``.msg`` text of one type, ``pkg/msg/Name`` or ``pkg/Name``."""
    package, message = _short(name)
    return resources.files("testbed.interop").joinpath("msg", package, f"{message}.msg").read_text()


def dependencies(name: str) -> list[str]:
    """The non-primitive field types of ``name`` (``pkg/Name``), depth first, each once, in the
    order rosbag2 lists them."""
    seen: list[str] = []

    def visit(full: str):
        package, _ = _short(full)
        for line in text(full).splitlines():
            line = line.split("#", 1)[0]
            tokens = line.split()
            if len(tokens) < 2 or "=" in line:   # blank, or a constant
                continue
            kind = re.sub(r"(\[.*\]|<=\d+)+$", "", tokens[0])
            if kind in PRIMITIVES:
                continue
            dep = kind if "/" in kind else f"{package}/{kind}"
            if dep not in seen:
                seen.append(dep)
                visit(dep)

    visit(name)
    return seen


@lru_cache(maxsize=None)
def definition(name: str) -> str:
    """The concatenated definition of ``name`` (``pkg/msg/Name``), the schema text ROS 2 MCAP files
    carry (``ros2msg`` encoding): the type's own text, then each dependency after a line of 80
    ``=`` and ``MSG: pkg/Name``."""
    package, message = _short(name)
    parts = [text(name).rstrip("\n")]
    for dep in dependencies(f"{package}/{message}"):
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
