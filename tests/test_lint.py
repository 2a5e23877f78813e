"""The whole tree passes ruff (pyproject.toml [tool.ruff]: line length 120, pyflakes,
pycodestyle, import order, bugbear, pyupgrade, numpy deprecations, no print in the library)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    run = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
