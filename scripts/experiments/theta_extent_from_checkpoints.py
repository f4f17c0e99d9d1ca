#!/usr/bin/env python3
"""Add ``theta_extent`` (each run's max|θ| at the end) to the results.json of a final's copy,
for jobs made before the trainer recorded it, from the checkpoint the job saved when it
finished (the same θ the trainer reads for it). The source folder is only read.

    usage: theta_extent_from_checkpoints.py SOURCE COPY
"""

import json
import sys
from pathlib import Path

import torch

from torch_homing.trainers.study import theta_extent


def main(source: Path, copy: Path) -> None:
    for results in sorted(copy.glob("*/results.json")):
        record = json.loads(results.read_text())
        checkpoint = source / results.parent.name / "checkpoint.pt"
        if "theta_extent" in record or record.get("status") != "finished":
            continue
        if not checkpoint.is_file():
            print(f"{results.parent.name}: no {checkpoint}: theta_extent left out", file=sys.stderr)
            continue
        theta = torch.load(checkpoint, map_location="cpu", weights_only=False)["q"]["theta"]
        record["theta_extent"] = theta_extent(theta).tolist()
        record["theta_extent_from"] = f"{checkpoint} (added after the run)"
        results.write_text(json.dumps(record, indent=2))
        extents = [f"{x:.2g}" for x in record["theta_extent"]]
        print(f"{results.parent.name}: max|θ| per run {extents}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))
