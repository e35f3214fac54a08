"""The Foxglove layout shipped with the package: ``LAYOUT``, the path of ``foxglove_layout.json``
(a 3D view of /formation/markers beside plots of the scalar series; built by
``python -m tools.foxglove_layout`` with the Foxglove SDK's layout classes). In Foxglove:
Layouts → Import from file…, then open a run's run.mcap."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

LAYOUT = Path(str(resources.files("testbed.interop") / "foxglove_layout.json"))
