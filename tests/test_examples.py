"""The examples run as scripts."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_mountaincar_example_runs():
    script = EXAMPLES / "mountaincar_td_conj.py"
    args = [sys.executable, str(script), "--episodes", "2", "--trace", "dutch"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    steps = [int(s) for s in re.findall(r"episode \d+: (\d+) steps", proc.stdout)]
    assert len(steps) == 2 and all(1 <= s <= 200 for s in steps)  # v0's TimeLimit is 200


def test_collector_example_runs():
    script = EXAMPLES / "collector_mountaincar.py"
    args = [sys.executable, str(script), "--episodes", "2", "--max-steps", "100"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    steps = [int(s) for s in re.findall(r"episode \d+: (\d+) steps", proc.stdout)]
    assert len(steps) == 2 and all(1 <= s <= 100 for s in steps)
