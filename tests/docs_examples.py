"""The examples of the README and docs, as the tests run them (``tests/test_docs.py``).

* Python: every fenced ``python`` block (mktestdocs' ``grab_code_blocks``), in order per file, in
  one namespace per file. A block whose fence reads ```` ```python illustration ```` is not run
  (it needs what a test machine lacks, e.g. rclpy); its first line says so.
* Commands: every ``python -m gdrl.*`` line of the README's ``bash`` blocks, continuation lines
  joined, comments dropped, rewritten to a tiny budget by :func:`tiny_command`.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from mktestdocs import grab_code_blocks

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
ILLUSTRATION = "python illustration"

# what a test machine lacks (a GPU, a cluster, an account): such commands are composed
# (--cfg all, the job's config and Hydra's, with its launcher), not run
NOT_HERE = ("device=cuda", "submitit_slurm", "logger=wandb")
# the budget of every command (conf/debug/tiny.yaml, and a few evaluation episodes)
TINY_TRAIN = {"debug": "tiny"}
TINY_EVAL = {"eval.episodes": "4", "eval.max_steps": "20", "eval.plot_episodes": "1"}
TINY_BENCH = {"suite.suites": "[random-v1]", "plot_episodes": "0"}  # one suite of the set
TINY_ROBUSTNESS = {"followers": "[rigid,leash]"}  # two rows of the grid


def python_blocks(path: Path) -> list[str]:
    """The runnable ``python`` blocks of ``path``, in order."""
    return grab_code_blocks(path.read_text(), lang="python")


def illustrations(path: Path) -> list[str]:
    return grab_code_blocks(path.read_text(), lang=ILLUSTRATION)


def commands(path: Path) -> list[str]:
    """Every ``python -m gdrl.*`` command line of ``path``'s ``bash`` blocks."""
    lines = []
    for block in grab_code_blocks(path.read_text(), lang="bash"):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if "python -m gdrl." in line:
                lines.append(line)
    return lines


def tiny_command(
    line: str, *, checkpoint: Path, sweep: Path, out: Path
) -> tuple[dict[str, str], list[str]]:
    """``line`` as ``(environment variables, argv after python)`` on a tiny budget:
    ``checkpoint=...`` and ``<date_time>`` paths point at the test's own runs, a sweep is one
    seed per variant, and what needs a GPU, a cluster or an account is only composed."""
    words = shlex.split(line)
    at = words.index("python")
    variables = dict(_split(w) for w in words[:at])
    app, args = words[at + 2], words[at + 3 :]
    if any(flag in line for flag in NOT_HERE):  # composed only: Hydra's --cfg excludes -m
        return variables, [
            "-m",
            app,
            *[a for a in args if a not in ("-m", "--multirun")],
            "--cfg",
            "all",
        ]
    if app == "gdrl.report":
        return variables, ["-m", app, str(sweep)]
    options = dict(_split(a) for a in args if "=" in a and not a.startswith("hydra.sweeper"))
    flags = [a for a in args if "=" not in a]
    for key, value in list(options.items()):
        if "<date_time>" in value or value == "...":
            options[key] = str(checkpoint)
    if app == "gdrl.train":
        options.pop("algo.total_frames", None)  # debug=tiny's budget
        if "seed" in options:
            options["seed"] = options["seed"].split(",")[0]
        if "-m" in flags:
            options["hydra.sweeper.params.seed"] = "0"  # one seed per swept variant
            options["hydra.sweep.dir"] = str(out)
        else:
            options["hydra.run.dir"] = str(out)
        options.update(TINY_TRAIN)
    else:
        tiny = {"gdrl.evaluate": TINY_EVAL, "gdrl.bench": TINY_BENCH}
        options.update({**tiny, "gdrl.bench.robustness": TINY_ROBUSTNESS}.get(app, {}))
        options["hydra.run.dir"] = str(out)
    overrides = [f"{k}={v}" for k, v in options.items()]
    return variables, ["-m", app, *flags, *overrides]


def _split(arg: str) -> tuple[str, str]:
    key, value = arg.split("=", 1)
    return key, value
