"""Every shell command the README and docs/ show runs, so a rename cannot break a page silently.

Each command of a ```bash block (continuations joined, comments dropped) is checked by the rule
for its program:

- ``homing-train``: the real command with ``dry_run=true`` and its folder in a scratch
  directory: Hydra composes it and every check a run makes passes (each job of a ``-m``
  sweep), and nothing is written;
- ``homing-report``, ``homing-catchment``, ``python script.py`` and ``python -m module``: the
  program exists and takes every ``--flag`` the page uses (its ``--help``); their inputs are
  a finished run's folders, which a page names by example;
- ``bash scripts/...``: the script exists and parses (``bash -n``); ``scripts/run.sh``'s
  subcommand is one it has;
- ``ruff``: run as written;
- what cannot run here is listed in :data:`NOT_RUN` with the reason (SLURM, hours, the
  suite itself).

A command no rule covers fails, naming its page and line.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```(bash|sh|shell)\n(.*?)^```", re.M | re.S)
#: program -> why it is not run here (it is a system, SLURM or hours-long command)
NOT_RUN = {
    "apt-get": "installs system packages (docs/cluster.md's SLURM set-up, as root)",
    "squeue": "needs the local SLURM cluster (tests/test_slurm.py runs cluster.md's recipe)",
    "setsid": "starts a days-long sweep in the background (its homing-train is the same command)",
    "mkdir": "makes an output folder",
    "eval": "exports the local SLURM cluster's variables (tests/test_slurm.py)",
}


@dataclass(frozen=True)
class Command:
    page: str
    line: int
    argv: tuple[str, ...]  # without leading VAR=value assignments

    @property
    def program(self) -> str:
        return Path(self.argv[0]).name

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: {shlex.join(self.argv)}"


def documented_commands() -> list[Command]:
    """Each command of each page's bash blocks (``a && b`` is two)."""
    found = []
    for page in PAGES:
        text = page.read_text()
        for block in FENCE.finditer(text):
            first = text.count("\n", 0, block.start(2)) + 1
            lines = block.group(2).splitlines()
            i = 0
            while i < len(lines):
                start, joined = i, lines[i]
                while joined.rstrip().endswith("\\"):
                    i += 1
                    joined = joined.rstrip()[:-1] + " " + lines[i]
                i += 1
                words = shlex.split(joined, comments=True)
                for part in _split_and(words):
                    while part and re.fullmatch(r"[A-Z_]+=.*", part[0]):
                        part = part[1:]  # MUJOCO_GL=egl and the like
                    if part:
                        rel = str(page.relative_to(ROOT))
                        found.append(Command(rel, first + start, tuple(part)))
    return found


def _split_and(words: list[str]) -> list[list[str]]:
    parts, part = [], []
    for w in words:
        if w == "&&":
            parts.append(part)
            part = []
        else:
            part.append(w)
    return [*parts, part]


COMMANDS = documented_commands()


def _run(argv: list[str], **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, **kwargs
    )


def _flags(argv: tuple[str, ...]) -> list[str]:
    return [a.split("=", 1)[0] for a in argv if a.startswith("--")]


def _check_flags(argv: list[str], used: list[str], cmd: Command) -> None:
    shown = _run([*argv, "--help"])
    assert shown.returncode == 0, f"{cmd}: --help failed:\n{shown.stderr[-2000:]}"
    missing = [f for f in used if f not in shown.stdout]
    assert not missing, f"{cmd}: {missing} not in the program's --help"


def check_homing_train(cmd: Command, tmp: Path) -> None:
    args = list(cmd.argv[1:])
    # resume=<a page's example folder>: no such run here, so the other settings are checked
    args = [a for a in args if not a.startswith("resume=") or a == "resume=auto"]
    folder = "hydra.sweep.dir" if "-m" in args else "hydra.run.dir"
    args = [a for a in args if not a.startswith(folder + "=")]
    result = _run([str(BIN / "homing-train"), *args, "dry_run=true", f"{folder}={tmp / 'job'}"])
    assert result.returncode == 0, f"{cmd}\nexit {result.returncode}:\n{result.stderr[-3000:]}"
    assert "dry_run:" in result.stdout, result.stdout
    assert not (tmp / "job").exists(), f"{cmd}: dry_run wrote {tmp / 'job'}"


def check_python(cmd: Command) -> None:
    args = list(cmd.argv[1:])
    if args[0] == "-m":
        target = [str(BIN / "python"), "-m", args[1]]
        used = _flags(tuple(args[2:]))
    else:
        script = ROOT / args[0]
        assert script.is_file(), f"{cmd}: no file {args[0]}"
        target, used = [str(BIN / "python"), str(script)], _flags(tuple(args[1:]))
    _check_flags(target, used, cmd)


def check_bash(cmd: Command) -> None:
    script = ROOT / cmd.argv[1]
    assert script.is_file(), f"{cmd}: no file {cmd.argv[1]}"
    parsed = _run(["bash", "-n", str(script)])
    assert parsed.returncode == 0, f"{cmd}: {parsed.stderr}"
    if script.name == "run.sh":
        sub = cmd.argv[2]
        assert re.search(rf"^\s*{re.escape(sub)}\)", script.read_text(), re.M), (
            f"{cmd}: scripts/run.sh has no subcommand {sub!r}"
        )


def check(cmd: Command, tmp: Path) -> str:
    """Run ``cmd``'s rule; what was checked (for the test's id)."""
    program = cmd.program
    if program in NOT_RUN:
        return "not run: " + NOT_RUN[program]
    if program == "homing-train":
        check_homing_train(cmd, tmp)
    elif program in ("homing-report", "homing-catchment"):
        _check_flags([str(BIN / program)], _flags(cmd.argv), cmd)
    elif program in ("python", "python3"):
        check_python(cmd)
    elif program == "bash":
        check_bash(cmd)
    elif program == "ruff":
        result = _run([str(BIN / "ruff"), *cmd.argv[1:]])
        assert result.returncode == 0, f"{cmd}: {result.stdout[-2000:]}{result.stderr[-2000:]}"
    else:
        pytest.fail(f"{cmd}: no rule for {program!r} in tests/test_doc_commands.py")
    return "ran"


def test_pages_show_commands():
    """The extraction finds the pages' commands (a broken fence would hide them all)."""
    pages = {c.page for c in COMMANDS}
    assert {"README.md", "docs/training.md", "docs/reproduce.md"} <= pages
    assert any(c.program == "homing-train" and "-m" in c.argv for c in COMMANDS)


@pytest.mark.parametrize("cmd", COMMANDS, ids=[f"{c.page}:{c.line}" for c in COMMANDS])
def test_documented_command(cmd: Command, tmp_path: Path):
    check(cmd, tmp_path)


def test_a_broken_command_fails(tmp_path: Path):
    """The rules catch what broke a page before: a renamed config and an unknown flag."""
    renamed = Command("x.md", 1, ("homing-train", "-m", "+experiment=paper_figurez"))
    with pytest.raises(AssertionError, match="exit 1"):
        check(renamed, tmp_path)
    flag = Command("x.md", 1, ("python", "benchmarks/run_all.py", "--quik"))
    with pytest.raises(AssertionError, match="--quik"):
        check(flag, tmp_path)
    with pytest.raises(pytest.fail.Exception, match="no rule"):
        check(Command("x.md", 1, ("frobnicate",)), tmp_path)
