"""The committed tidy tables (docs/evidence/) as the drift tests read them.

Each table has a ``.json`` beside it that says what its columns mean; the definitions below are
those, computed here from the rows (the project's report code is not used), with the test's own
statistics (``tests/independent_stats.py``).
"""

from __future__ import annotations

import csv
import functools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    from tests import independent_stats as st
except ModuleNotFoundError:  # run as a script: python tests/test_results_drift.py
    import independent_stats as st

ROOT = Path(__file__).resolve().parents[1]
#: the committed tables; a recipe points this at the tables it just made (scripts/reproduce/)
EVIDENCE = Path(os.environ.get("TORCH_HOMING_EVIDENCE", ROOT / "docs" / "evidence"))
#: the committed tables that no recipe remakes with the answer's (the grid's and the levers')
COMMITTED = ROOT / "docs" / "evidence"
DOMAINS = {"MountainCar": "mountaincar", "Acrobot": "acrobot", "homing world": "homing"}


@functools.cache
def read_csv(path: Path) -> list[dict[str, str]]:
    """A table's rows (read once per session: the rows are shared, not to be changed)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# -- the finals and studies (steps per episode and the other per-run columns) --------------------


def final_rows(domain: str, tables: str = "") -> list[dict[str, str]]:
    """A domain's final table (``tables``: the suffix of another set of tables, e.g.
    ``_recipe``)."""
    return read_csv(EVIDENCE / f"{DOMAINS[domain]}_final{tables}.csv")


def final_runs(domain: str, label: str, key: str = "steps", tables: str = "") -> np.ndarray:
    """One per-run column of every run labelled ``label`` in the domain's final table."""
    rows = final_rows(domain, tables)
    x = np.array([float(r[key]) for r in rows if r["algorithm"] == label])
    if len(x) == 0:
        labels = sorted({r["algorithm"] for r in rows})
        raise AssertionError(f"{domain}: no runs labelled {label!r}; the table has {labels}")
    return x


def final_labels(domain: str, tables: str = "") -> list[str]:
    """The final's learners, in table order."""
    return list(dict.fromkeys(r["algorithm"] for r in final_rows(domain, tables)))


def study_label(row: dict[str, str]) -> tuple[str, str]:
    """A final row's algorithm as the study tables name it (the trace kind apart)."""
    if row["form"] == "fixed":
        return f"TD({float(row['lam']):g})", row["trace"]
    return f"TD-conj {row['form']} [{row['reading']}]", row["trace"]


def study_best(domain: str, tables: str = "") -> dict[tuple[str, str], float]:
    """Per (algorithm, trace): the study measure (mean return over episodes 1..N, higher is
    better) at its best α₀, α₀ where a run diverged excluded, as the study report picks."""
    best: dict[tuple[str, str], float] = {}
    for r in read_csv(EVIDENCE / f"{DOMAINS[domain]}_study{tables}.csv"):
        if r["measure"] != "return" or int(r["diverged"]) or not r["mean"]:
            continue
        key = (r["algorithm"], r["trace"])
        best[key] = max(best.get(key, -math.inf), float(r["mean"]))
    return best


def best_label(domain: str, conj: bool, trace: str | None, tables: str = "") -> str:
    """The final's label of the best TD-conj (``conj``) or TD(λ) on the study data, among the
    pairs the final ran (and of one trace kind if ``trace``)."""
    finals = {study_label(r): r["algorithm"] for r in final_rows(domain, tables)}
    scores = study_best(domain, tables)
    family = [k for k in finals if k[0].startswith("TD-conj") == conj and trace in (None, k[1])]
    return finals[max(family, key=lambda k: scores[k])]


@dataclass(frozen=True)
class Pair:
    """A comparison of A against B on one per-run column, lower better unless ``higher``."""

    a: np.ndarray
    b: np.ndarray
    higher: bool = False

    @property
    def diff(self) -> float:
        return float(self.a.mean() - self.b.mean())

    @property
    def welch(self) -> float:
        return st.welch_p(self.a, self.b)

    @property
    def mann_whitney(self) -> float:
        return st.mann_whitney_p(self.a, self.b)

    @property
    def a_better(self) -> bool:
        """Whether A's mean lies on the better side of B's."""
        return self.diff > 0 if self.higher else self.diff < 0

    def verdict(self, rule=st.verdict) -> str:
        """SPEC §6's word for "A is better" (``rule``: another rule, for the self-tests)."""
        return rule(self.welch, self.mann_whitney, self.a_better)


def final_pair(domain: str, a: str, b: str, key: str = "steps", tables: str = "") -> Pair:
    """A against B on a final's per-run column (steps per episode, or Σ|Δθ|: lower better)."""
    return Pair(final_runs(domain, a, key, tables), final_runs(domain, b, key, tables))


# -- the catchment grid (docs/evidence/catchment_starts.json, levers.json) -----------------------

Starts = list[dict[str, float]]  # one run's grid: a row per start


@dataclass(frozen=True)
class GridMeasure:
    """A per-run measure of the grid: its key in levers_runs.csv, its title on the pages, its
    direction, whether it is a share of starts (Wilson over the pooled starts) and its range."""

    key: str
    title: str
    higher: bool
    share: bool
    bounds: tuple[float, float]

    @property
    def digits(self) -> int:
        return 0 if self.key == "angular_error_deg" else 2


MEASURES = (
    GridMeasure("return_ratio", "return ratio", True, True, (0.0, 1.0)),
    GridMeasure("within_125", "home within 1.25 × shortest", True, True, (0.0, 1.0)),
    GridMeasure("median_efficiency", "median route efficiency", True, False, (0.0, 1.0)),
    GridMeasure("angular_error_deg", "first-move angular error (°)", False, False, (0.0, 180.0)),
)


@functools.cache
def grid_runs(pattern: str, table: Path = COMMITTED / "catchment_starts.csv") -> dict[str, Starts]:
    """Every run (policy) whose name matches ``pattern``: its per-start rows, in table order
    (once per session: shared, not to be changed)."""
    runs: dict[str, Starts] = {}
    for r in read_csv(table):
        if re.fullmatch(pattern, r["policy"]):
            runs.setdefault(r["policy"], []).append(
                {k: float(v) for k, v in r.items() if k != "policy"}
            )
    if not runs:
        raise AssertionError(f"{table.name} has no policy matching {pattern!r}")
    return runs


def run_measure(starts: Starts, key: str) -> float:
    """One run's grid measure from its starts, as catchment_starts.json and levers.json define
    them: the return ratio is the share of starts home (within 400 steps), ``within_125`` the
    share home within 1.25 × the shortest route, the median route efficiency the median of
    min(1, shortest / steps) with 0 for a start not home, the angular error the mean first-move
    error, the median steps home the median steps of the starts that got home."""
    if key == "return_ratio":
        return float(np.mean([s["home"] for s in starts]))
    if key == "within_125":
        return float(np.mean([s["within_125"] for s in starts]))
    if key == "median_efficiency":
        return float(np.median([s["efficiency"] for s in starts]))
    if key == "angular_error_deg":
        return float(np.mean([s["angle_error_deg"] for s in starts]))
    if key == "median_steps_home":
        return float(np.median([s["steps"] for s in starts if s["home"]]))
    raise KeyError(key)


def per_run(runs: list[Starts], key: str) -> np.ndarray:
    return np.array([run_measure(starts, key) for starts in runs])


def pooled_interval(starts: Starts, m: GridMeasure) -> tuple[float, float, float]:
    """A grid measure over starts pooled across runs, with its 95 % interval over the starts
    (benchmark.md: Wilson for the shares, order statistics for the median, Student t for the
    mean angle)."""
    column = {"return_ratio": "home", "within_125": "within_125"}.get(m.key)
    if column is not None:
        return st.wilson(sum(s[column] for s in starts), len(starts))
    if m.key == "median_efficiency":
        return st.median_interval([s["efficiency"] for s in starts])
    return st.t_interval([s["angle_error_deg"] for s in starts])


def learner_interval(runs: list[Starts], m: GridMeasure) -> tuple[float, float, float]:
    """A learner's mean over its runs with its 95 % interval, as the grid comparisons state:
    Wilson over the starts pooled across its runs for a share, Student t over the runs for the
    others, clipped to the measure's range."""
    if m.share:
        return pooled_interval([s for starts in runs for s in starts], m)
    return st.t_interval(per_run(runs, m.key), m.bounds)
