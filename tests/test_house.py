"""The house rules a newcomer relies on, checked where CI runs them (issue 29).

``ruff check .`` with the project's configuration (pyproject's ``[tool.ruff]``: pyflakes and import
order) reports nothing: an unused import, an undefined name or an import out of order fails here,
so the README's one test command also runs the lint.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUFF = [sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise"]   # ruff is in [test]


def test_ruff_finds_nothing_to_report():
    proc = subprocess.run([*RUFF, "."], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_ruff_checks_pyflakes_and_import_order_on_the_whole_tree():
    """The configuration is the one the docstring promises: a probe file with an unused import and
    two imports out of order gives exactly F401 and I001."""
    probe = "import sys\nimport os\n\nprint(os.sep)\n"
    proc = subprocess.run([*RUFF, "--stdin-filename", "testbed/probe.py", "-"], cwd=ROOT, input=probe,
                          capture_output=True, text=True, timeout=60)
    codes = {line.split()[1] for line in proc.stdout.splitlines() if line.startswith("testbed/probe.py:")}
    assert proc.returncode == 1 and codes == {"F401", "I001"}, proc.stdout + proc.stderr
