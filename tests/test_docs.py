"""The README's and the docs' examples run: every Python block (in ``make test``), and every
command line of the README on a tiny budget (``make docs-check``, which CI runs).

The Python blocks run with ``TORCHDYNAMO_DISABLE=1``, torch's own switch that makes
``torch.compile`` a no-op, so the LiDAR's compile (about 10 s) does not dominate them.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.docs_examples import (
    DOCUMENTS,
    ROOT,
    commands,
    illustrations,
    python_blocks,
    tiny_command,
)

RUN_BLOCKS = """
import sys
from tests.docs_examples import python_blocks
from pathlib import Path
namespace = {"__name__": "__main__"}
for number, block in enumerate(python_blocks(Path(sys.argv[1])), 1):
    try:
        exec(compile(block, f"{sys.argv[1]}, python block {number}", "exec"), namespace)
    except Exception:
        print(f"--- {sys.argv[1]}, python block {number} ---\\n{block}", file=sys.stderr)
        raise
"""

WITH_PYTHON = [p for p in DOCUMENTS if python_blocks(p)]


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}


@pytest.mark.parametrize("path", WITH_PYTHON, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_blocks_run(path):
    done = subprocess.run(
        [sys.executable, "-c", RUN_BLOCKS, str(path)],
        cwd=ROOT,
        env=_env(TORCHDYNAMO_DISABLE="1"),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-4000:]


def test_illustrations_are_few_and_say_so():
    found = [(p, b) for p in DOCUMENTS for b in illustrations(p)]
    assert len(found) <= 2
    for path, block in found:
        assert block.lstrip().startswith("# illustration"), path


def test_the_readme_has_commands_to_check():
    lines = commands(ROOT / "README.md")
    assert len(lines) >= 15
    assert any("gdrl.evaluate" in line for line in lines)
    assert any("gdrl.report" in line for line in lines)


README_COMMANDS = commands(ROOT / "README.md")


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """A tiny training run's checkpoint and a tiny sweep, for the commands that read them."""
    base = tmp_path_factory.mktemp("runs")
    run = [sys.executable, "-m", "gdrl.train", "debug=tiny", f"hydra.run.dir={base / 'run'}"]
    subprocess.run(run, cwd=ROOT, env=_env(), check=True, capture_output=True)
    sweep = [
        sys.executable,
        "-m",
        "gdrl.train",
        "-m",
        "debug=tiny",
        "reward=robot_only,paper",
        f"hydra.sweep.dir={base / 'sweep'}",
    ]
    subprocess.run(sweep, cwd=ROOT, env=_env(), check=True, capture_output=True)
    return base / "run" / "checkpoint.pt", base / "sweep"


@pytest.mark.slow
@pytest.mark.parametrize("line", README_COMMANDS)
def test_readme_command_runs(line, tiny_runs, tmp_path):
    checkpoint, sweep = tiny_runs
    variables, argv = tiny_command(line, checkpoint=checkpoint, sweep=sweep, out=tmp_path / "out")
    done = subprocess.run(
        [sys.executable, *argv],
        cwd=ROOT,
        env=_env(**variables),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, f"{argv}\n{done.stderr[-4000:]}"
