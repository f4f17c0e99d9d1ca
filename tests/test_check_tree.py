"""scripts/check_tree.py (run by .ci/run): machine paths and files over 1 MB fail the tree."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("check_tree", ROOT / "scripts" / "check_tree.py")
check_tree = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check_tree)


def repo(tmp_path: Path, files: dict[str, bytes]) -> Path:
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    subprocess.run(["git", "-C", str(tmp_path), "add", "."], check=True)
    return tmp_path


# built from parts, so that this file does not hold the paths it tests for
WORK, ROOT_HOME = "/" + "work/exp4", "/" + "root/x"


def test_machine_paths_and_large_files_are_named(tmp_path):
    root = repo(tmp_path, {
        "notes.md": f"ran in {WORK}/outputs and {ROOT_HOME}\nsee outputs/final and https://a.b/work/x\n".encode(),
        "big.csv": b"0" * (check_tree.MAX_BYTES + 1),
        "image.png": b"\x89PNG\0/work/inside/a/binary",
        "slurm.sh": b"DIR=${SLURM_LOCAL_DIR:-${TMPDIR:-/tmp}/torch-homing-slurm}\n",
    })  # fmt: skip
    found = check_tree.problems(root)
    assert f"notes.md:1: machine path '{WORK}'" in found
    assert f"notes.md:1: machine path '{ROOT_HOME}'" in found
    assert not any(p.startswith("notes.md:2") for p in found)  # relative paths, URLs
    assert any(p.startswith("big.csv:") and "over the 1 MB" in p for p in found)
    assert not any(p.startswith(("image.png", "slurm.sh")) for p in found)


def test_this_checkout_passes():
    assert check_tree.problems(ROOT) == []
