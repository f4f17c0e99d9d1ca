"""Fail on what a clone should not carry: absolute paths of one machine in tracked text files,
and tracked files over 1 MB (logs, per-episode dumps, checkpoints belong in outputs/).

    python scripts/check_tree.py          # exit 1 and a line per problem, else exit 0

Run by .ci/run. A path is "of one machine" when it starts at a home, scratch or temp folder
(/work/, /tmp/, /root/, /home/, /Users/, ...); a script's default folder is written through its
variable (``${TMPDIR:-/tmp}/name``), which is not one machine's path.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

MAX_BYTES = 1_000_000
MACHINE_PATH = re.compile(
    r"(?<![\w.~/:$}\-])/(?:work|tmp|root|home|Users|mnt|scratch|srv|private)/[\w.\-]+"
)


def tracked(root: Path) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True)
    return [root / name for name in out.stdout.decode().split("\0") if name]


def problems(root: Path) -> list[str]:
    found = []
    for path in tracked(root):
        if not path.is_file():
            continue  # deleted in the work tree, not yet committed
        name = path.relative_to(root)
        size = path.stat().st_size
        if size > MAX_BYTES:
            found.append(f"{name}: {size:,} bytes, over the 1 MB a tracked file may hold")
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary
        for number, line in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
            for match in MACHINE_PATH.finditer(line):
                found.append(f"{name}:{number}: machine path {match.group(0)!r}")
    return found


def main() -> int:
    root = Path(__file__).resolve().parents[1]
    found = problems(root)
    for line in found:
        print(line)
    if found:
        print(
            f"check_tree: {len(found)} problem(s); write paths relative to the checkout "
            "(outputs/..., docs/...) and keep large files out of git"
        )
        return 1
    print(f"check_tree: {len(tracked(root))} tracked files, no machine paths, none over 1 MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
