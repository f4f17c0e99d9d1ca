"""docs/streaming.md's answers are recomputed from their committed per-run tables: every line
that ``scripts/tidy_stream.py --compare`` prints for each domain's table (CartPole-v1,
Acrobot-v1) stands in the page as printed (the study's choice of α, each final's mean, CI,
share ≥ 450, p values and verdict)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "evidence" / "stream_cartpole_runs.csv"
TABLES = {
    "CartPole-v1": TABLE,
    "Acrobot-v1": ROOT / "docs" / "evidence" / "stream_acrobot_runs.csv",
}


def compare(table: Path, env: str = "CartPole-v1") -> str:
    """What ``tidy_stream.py --compare`` prints for ``table``."""
    script = ROOT / "scripts" / "tidy_stream.py"
    args = [sys.executable, str(script), "--compare", str(table), "--env", env]
    return subprocess.run(args, capture_output=True, text=True, timeout=120, check=True).stdout


@pytest.mark.parametrize("env", TABLES)
def test_every_line_of_the_streaming_answer_is_recomputed_from_the_table(env):
    out = compare(TABLES[env], env)
    page = (ROOT / "docs" / "streaming.md").read_text()
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) >= 8
    missing = [line for line in lines if line not in page]
    assert not missing, "\n".join(missing)


def test_a_changed_run_changes_the_answer(tmp_path):
    rows = TABLE.read_text().splitlines()
    header, body = rows[0], rows[1:]
    final = next(i for i, r in enumerate(body) if r.startswith("final,hs,"))
    cells = body[final].split(",")
    cells[6] = "1.0"  # one hs final run's last-20 return
    body[final] = ",".join(cells)
    (tmp_path / "t.csv").write_text("\n".join([header, *body]) + "\n")
    out = compare(tmp_path / "t.csv")
    page = (ROOT / "docs" / "streaming.md").read_text()
    assert any(line not in page for line in out.splitlines() if line.startswith("| hs"))


def test_the_learning_curves_are_drawn_from_the_finals_csvs(tmp_path):
    rows = ["run,episode,step,return"]
    rows += [f"{r},{e},{20 * e},{-500 + 10 * e}" for r in range(2) for e in range(1, 30)]
    (tmp_path / "final_hs_a0.3_s1000.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "curves.png"
    script = ROOT / "scripts" / "plot_stream.py"
    subprocess.run([sys.executable, str(script), str(tmp_path), "--out", str(out)], check=True)
    assert out.stat().st_size > 1000
