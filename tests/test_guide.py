"""The user guide's code and the example scripts run as written.

Each page of docs/guide/ is a workflow: its ```python blocks, run top to bottom as one script
in a fresh folder that holds the repository's examples/ (as a reader would run them from the
repository root), must finish without an error; so must the README's Python block and each
examples/*.py script (given an output folder). Their asserts are the reader's checks."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "guide"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
# the workflows the guide must cover, one page each (issue 11)
WORKFLOWS = ("gantry_design", "gantry_simulate", "arm_simulate", "arm_solve", "arm_verify")


def python_blocks(path: Path) -> str:
    return "\n".join(BLOCK.findall(path.read_text(encoding="utf-8")))


def run_python(args: list[str], folder: Path) -> subprocess.CompletedProcess:
    (folder / "examples").symlink_to(ROOT / "examples")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, *args], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_guide_has_a_page_for_each_workflow():
    pages = {p.stem for p in GUIDE.glob("*.md")}
    assert set(WORKFLOWS) <= pages
    for name in WORKFLOWS:
        assert python_blocks(GUIDE / f"{name}.md").strip(), f"{name}.md has no python block"


@pytest.mark.slow
@pytest.mark.parametrize("page", sorted(p.name for p in GUIDE.glob("*.md") if python_blocks(p).strip()))
def test_guide_page_runs(page, tmp_path):
    script = tmp_path / "page.py"
    script.write_text(python_blocks(GUIDE / page), encoding="utf-8")
    run = run_python([str(script)], tmp_path)
    assert run.returncode == 0, f"{page}:\n{run.stdout}\n{run.stderr}"


@pytest.mark.slow
def test_readme_python_runs(tmp_path):
    code = python_blocks(ROOT / "README.md")
    assert code.strip(), "the README shows no Python"
    script = tmp_path / "readme.py"
    script.write_text(code, encoding="utf-8")
    run = run_python([str(script)], tmp_path)
    assert run.returncode == 0, f"README:\n{run.stdout}\n{run.stderr}"


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "examples").glob("*.py")))
def test_example_script_runs(script, tmp_path):
    run = run_python([str(ROOT / "examples" / script), str(tmp_path / "out")], tmp_path)
    assert run.returncode == 0, f"{script}:\n{run.stdout}\n{run.stderr}"
    assert (tmp_path / "out").is_dir() and any((tmp_path / "out").rglob("*")), f"{script} wrote nothing"
