"""Where results come from: the machine and the versions of the code that made them."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
from pathlib import Path

PACKAGES = ("formation-testbed", "numpy", "pybullet", "ompl", "ray")


def machine() -> dict:
    """The CPU's model name, the number of cores, Python's version and the platform."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}


def versions() -> dict:
    """The installed versions of the packages a result depends on (None: not installed), and the git
    commit of this checkout when it is one (``commit``, ``dirty``: uncommitted changes to tracked files)."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out.update(_git(Path(__file__).resolve().parents[2]))
    return out


def _git(root: Path) -> dict:
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()

    if not (root / ".git").exists():
        return {"commit": None, "dirty": None}
    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}
