"""The published tables cannot drift from their data: every checked cell of docs/results.md and
docs/benchmark.md is recomputed from the committed per-run and per-start tables (docs/evidence/)
with the test's own statistics (tests/independent_stats.py, not the project's report code, so a
wrong rule there cannot pass by agreeing with itself) and compared with the page cell by cell.

- results.md's answer table and the MountainCar recipe's (per row: A's and B's mean ± 95 %
  Student-t CI over runs, A − B, Welch's and Mann–Whitney's p, SPEC §6's verdict, and, for a
  "best" row, that A and B are the best of their family on the *study* data), and the homing
  world's after-learning shares (Wilson over the pooled episodes, Welch's p over the runs).
- benchmark.md's catchment table (each policy's starts pooled), its three SPEC §6 comparisons on
  the grid (the run as the unit) and its levers table (Holm over the arms).

Each table's rows are listed here: a row deleted from a page fails, naming it. A number matches
when the recomputed one rounds to the digits the page shows. A message names the page, the table
(its heading), the row and the column, what the page says and what the data give. The numbers in
the pages' prose are tests/test_prose_drift.py's.

``python tests/test_results_drift.py`` prints the recomputed answer rows in the page's format,
from ``$TORCH_HOMING_EVIDENCE`` if set (the recipes in scripts/reproduce/ do that).
"""

from __future__ import annotations

import functools
import os

import numpy as np
import pytest

try:
    from tests import drift_evidence as ev
    from tests import drift_pages as pg
    from tests import independent_stats as st
except ModuleNotFoundError:  # run as a script: python tests/test_results_drift.py
    import drift_evidence as ev
    import drift_pages as pg
    import independent_stats as st

ROOT = ev.ROOT
RESULTS, BENCHMARK = "docs/results.md", "docs/benchmark.md"


def page(name: str) -> str:
    return (ROOT / name).read_text()


#: the tables this file checks, as (page, heading, first header cell): the prose test leaves
#: their cells to this file
CHECKED_TABLES = (
    (RESULTS, "## The answer", "domain"),
    (RESULTS, "## Limits", "domain"),
    (RESULTS, "## The answer", "A vs B"),
    (BENCHMARK, "## The answer", "policy"),
    (BENCHMARK, "## The final's learners on the grid", "measure"),
    (BENCHMARK, "## The default's levers (0.3.0)", "measure"),
    (BENCHMARK, "## A neural Q and a flat α", "measure"),
)


def where(name: str, table: pg.Table, row: str) -> str:
    return f'{name}, table "{table.heading}", row "{row}"'


def cell(place: str, column: str, text: str, values) -> str:
    return f'{place}, column "{column}": the page says {text!r}, the data give {pg.fmt(values)}'


def said(place: str, column: str, text: str, want: str) -> str:
    return f'{place}, column "{column}": the page says {text!r}, the data give {want!r}'


# -- results.md: the answer ------------------------------------------------------------------------

VERDICT = '"TD-conj is better"'
#: per domain, SPEC §6's pairs fixed before the finals, as the answer lists them (the homing
#: final ran one TD(λ) with accumulating traces, hs's TD(0.5) control, so it has no
#: accumulating-only row)
FIXED_PAIRS = {
    "MountainCar": (
        "best of each",
        "the paper's hs vs the best TD(λ)",
        "best of each, accumulating traces only",
        "hs vs its TD(0.5) control",
    ),
    "homing world": (
        "best of each",
        "the paper's hs vs the best TD(λ)",
        "hs vs its TD(0.5) control",
    ),
    "Acrobot": (
        "best of each",
        "the paper's hs vs the best TD(λ)",
        "best of each, accumulating traces only",
        "hs vs its TD(0.5) control",
    ),
}
ANSWER = (RESULTS, "## The answer", "domain")
#: the MountainCar recipe run from scratch on another CPU: its rows and its own tables
RECIPE = (RESULTS, "## Limits", "domain")


def answer_name(row: dict[str, str]) -> str:
    return f"{pg.plain(row['domain'])} | {pg.plain(row['comparison'])}"


def expected_pair(row: dict[str, str], tables: str = "") -> tuple[str, str]:
    """What the row's comparison says A and B must be: the best of each family on the study data,
    or the paper's hs and its control."""
    domain, what = pg.plain(row["domain"]), pg.plain(row["comparison"])
    trace = "accumulating" if "accumulating" in what else None
    if what.startswith("best of each"):
        conj, fixed = (ev.best_label(domain, c, trace, tables) for c in (True, False))
        return conj, fixed
    hs = "TD-conj hs [paper]"  # the paper's own: hs, accumulating traces, reading=paper
    if what.startswith("the paper's hs"):
        return hs, ev.best_label(domain, False, None, tables)
    if what.startswith("hs vs its TD(0.5) control"):
        return hs, "TD(0.5)"  # the same (accumulating) traces, the gradient reading
    raise AssertionError(f"{domain}: a comparison the test does not know: {what!r}")


def recompute(row: dict[str, str], tables: str = "", rule=st.verdict) -> dict[str, list | str]:
    """The row's cells from the runs of the learners it names (steps per episode: lower is
    better), as values per column."""
    domain = pg.plain(row["domain"])
    a, b = pg.plain(row["TD-conj (A)"]), pg.plain(row["TD(λ) (B)"])
    pair = ev.final_pair(domain, a, b, tables=tables)
    return {
        "A ± 95 % CI": list(st.mean_ci(pair.a)),
        "B ± 95 % CI": list(st.mean_ci(pair.b)),
        "A − B": [pair.diff],
        "Welch p": [pair.welch],
        "Mann–Whitney p": [pair.mann_whitney],
        VERDICT: pair.verdict(rule),
    }


def answer_row_problems(place: str, row: dict[str, str], tables: str = "", rule=st.verdict):
    got, out = recompute(row, tables, rule), []
    for column, want in got.items():
        text = row[column]
        if isinstance(want, str):
            if pg.plain(text) != want:
                out.append(said(place, column, pg.plain(text), want))
        elif not pg.cell_agrees(text, want):
            out.append(cell(place, column, text, want))
    for column, want in zip(("TD-conj (A)", "TD(λ) (B)"), expected_pair(row, tables), strict=True):
        if pg.plain(row[column]) != want:
            out.append(said(place, column, pg.plain(row[column]), f"{want} (the study's pick)"))
    return out


def answer_problems(text: str, spec=ANSWER, want=FIXED_PAIRS, tables="", rule=st.verdict):
    """Every mismatch of an answer table, and every fixed pair it lacks."""
    name, heading, first = spec
    table = pg.find_table(text, heading, first, column=VERDICT)
    names = [answer_name(r) for r in table.rows]
    wanted = [f"{d} | {c}" for d, comparisons in want.items() for c in comparisons]
    out = pg.missing_rows(f'{name}, table "{heading}"', names, wanted)
    for row, row_name in zip(table.rows, names, strict=True):
        out += answer_row_problems(where(name, table, row_name), row, tables, rule)
    return out


def test_every_answer_cell_is_recomputed_from_the_committed_tables():
    problems = answer_problems(page(RESULTS))
    assert not problems, "\n".join(problems)


@pytest.mark.skipif("TORCH_HOMING_EVIDENCE" in os.environ, reason="the committed tables only")
def test_the_recipe_rows_are_recomputed_from_the_recipes_tables():
    recipe_pairs = {"MountainCar": FIXED_PAIRS["MountainCar"]}
    problems = answer_problems(page(RESULTS), RECIPE, recipe_pairs, tables="_recipe")
    assert not problems, "\n".join(problems)


# -- results.md: the homing world's after-learning shares ----------------------------------------

SHARES = (RESULTS, "## The answer", "A vs B")
#: the table's short names of the homing final's learners
SHORT = {
    "fr [gradient]": "TD-conj fr [gradient]",
    "hs [paper]": "TD-conj hs [paper]",
    "TD(0.95) [dutch]": "TD(0.95) [dutch]",
    "TD(0.5)": "TD(0.5)",
}
SHARE_ROWS = (
    "fr [gradient] vs TD(0.95) [dutch]",
    "hs [paper] vs TD(0.95) [dutch]",
    "hs [paper] vs TD(0.5)",
)
#: a column → the start in homing_final.csv's ``eval_<start>_*`` columns
STARTS = {
    "from the training start": "train_start",
    "from random starts": "random_start",
    "kidnapped at step 60": "kidnapped",
}


def homing_shares(label: str, start: str) -> tuple[np.ndarray, tuple[float, float, float]]:
    """A learner's per-run shares of evaluation episodes home within 185 steps from ``start``,
    and the pooled share with its Wilson interval over the pooled episodes."""
    shares = ev.final_runs("homing world", label, f"eval_{start}_within_185")
    episodes = ev.final_runs("homing world", label, f"eval_{start}_episodes")
    return shares, st.wilson(round(float(shares @ episodes)), int(episodes.sum()))


def share_cell(row: str, column: str) -> list[float]:
    """A cell's values: A's pooled share [Wilson], B's, and Welch's p over the per-run
    shares."""
    a, b = (SHORT[n] for n in row.split(" vs "))
    (x, ci_a), (y, ci_b) = homing_shares(a, STARTS[column]), homing_shares(b, STARTS[column])
    return [*ci_a, *ci_b, st.welch_p(x, y)]


def share_problems(text: str) -> list[str]:
    name, heading, first = SHARES
    table = pg.find_table(text, heading, first)
    names = [r[first] for r in table.rows]
    out = pg.missing_rows(f'{name}, table "{heading}"', names, list(SHARE_ROWS))
    for row in table.rows:
        for column in STARTS:
            want = share_cell(row[first], column)
            if not pg.cell_agrees(row[column], want):
                out.append(cell(where(name, table, row[first]), column, row[column], want))
    return out


def test_the_homing_shares_are_recomputed_from_the_final():
    problems = share_problems(page(RESULTS))
    assert not problems, "\n".join(problems)


def test_no_after_learning_share_differs_significantly():
    """results.md: "neither the best TD-conj nor the paper's hs homes within 185 steps ...
    significantly more or less often than the best TD(λ), and hs not than its TD(0.5) control,
    from any start": SPEC §6's verdict on each of the table's cells."""
    assert "significantly more or less often than the best TD(λ)" in " ".join(page(RESULTS).split())
    for row in SHARE_ROWS:
        a, b = (SHORT[n] for n in row.split(" vs "))
        for start in STARTS.values():
            pair = ev.Pair(homing_shares(a, start)[0], homing_shares(b, start)[0], higher=True)
            assert pair.verdict() == "not significant", (row, start, pair.welch, pair.mann_whitney)


# -- benchmark.md: the catchment table -------------------------------------------------------------

CATCHMENT = (BENCHMARK, "## The answer", "policy")
#: every row of the table with per-start rows → its runs in evidence/catchment_starts.csv (a
#: pattern: the seed-1000 run, then one per seed); "N runs" in a name is checked too
CATCHMENT_ROWS = {
    "shortest route (oracle: true pose)": "shortest_route",
    "image-difference run-and-tumble (classical)": "run_and_tumble",
    "flagship (the default): run 0": "flagship_run0",
    "flagship: run 1": "flagship_run1",
    "flagship: the mean θ": "flagship_mean_theta",
    "flagship, **300 episodes**: run 0": "flagship_300_episodes_run0",
    "flagship, **λ = 0.9**: run 1": r"flagship_lambda0\.9_run1",
    "flagship, **λ = 0.8**: run 1": r"flagship_lambda0\.8_run1",
    "flagship, **ε₀ = 0**: run 0": "flagship_greedy_run0",
    "flagship, **α nearly constant**: run 1": "flagship_alpha_flat_run1",
    "TD-conj hs [gradient, dutch, ours], 6 runs": r"td_conj_hs_dutch(_s\d+)?",
    "TD-conj hs [paper], 4 runs": r"td_conj_hs_paper(_s\d+)?",
    "TD-conj fr [gradient], 4 runs": r"td_conj_fr(_s\d+)?",
    "TD(0.95) [dutch], 6 runs": r"sarsa_lambda_0\.95_dutch(_s\d+)?",
    "*probe*: fit to the oracle's **actions**, whole view": "imitate_actions_s1",
    "*probe*: fit to the oracle's **actions**, 4 strips": "imitate_actions_s4",
    "*probe*: fit to the oracle's **action values**, whole view": "imitate_values_s1",
    "*probe*: fit to the oracle's **action values**, 4 strips": "imitate_values_s4",
}
#: rows measured before per-start tables were kept (none now)
CATCHMENT_NOT_KEPT: tuple[str, ...] = ()


def catchment_cells(pattern: str) -> dict[str, list[float]]:
    """A row's cells from its runs' starts, pooled (benchmark.md: "95 % intervals over the
    starts, pooled over a row's runs")."""
    starts = [s for run in ev.grid_runs(pattern).values() for s in run]
    cells = {m.title: list(ev.pooled_interval(starts, m)) for m in ev.MEASURES}
    cells["median steps home"] = [ev.run_measure(starts, "median_steps_home")]
    return cells


def catchment_problems(text: str) -> list[str]:
    name, heading, first = CATCHMENT
    table = pg.find_table(text, heading, first)
    names = [r[first] for r in table.rows]
    out = pg.missing_rows(f'{name}, table "{heading}"', names, list(CATCHMENT_ROWS))
    for row, policy in zip(table.rows, names, strict=True):
        place = where(name, table, policy)
        if policy in CATCHMENT_NOT_KEPT:
            continue
        if policy not in CATCHMENT_ROWS:
            out.append(f"{place}: a row the test has no data for")
            continue
        runs = ev.grid_runs(CATCHMENT_ROWS[policy])
        if policy.endswith(" runs") and int(policy.split()[-2]) != len(runs):
            out.append(said(place, first, policy, f"{len(runs)} runs"))
        for column, want in catchment_cells(CATCHMENT_ROWS[policy]).items():
            if not pg.cell_agrees(row[column], want):
                out.append(cell(place, column, row[column], want))
    return out


def test_every_catchment_cell_is_recomputed_from_its_starts():
    problems = catchment_problems(page(BENCHMARK))
    assert not problems, "\n".join(problems)


def test_the_per_start_columns_follow_their_definitions():
    """catchment_starts.json: efficiency = min(1, shortest / steps), 0 if not home; within_125:
    home within 1.25 × the shortest route. The measures above read these columns."""
    for table in ("catchment_starts.csv", "levers_starts.csv"):
        for run in ev.grid_runs(".*", ev.COMMITTED / table).values():
            for s in run:
                eff = min(1.0, s["shortest"] / s["steps"]) if s["home"] else 0.0
                assert s["efficiency"] == pytest.approx(eff, rel=1e-5, abs=1e-6), (table, s)
                within = s["home"] and s["steps"] <= 1.25 * s["shortest"]
                assert s["within_125"] == float(within), (table, s)


# -- benchmark.md: the grid's SPEC §6 comparisons (the run is the unit) --------------------------

GRID = (BENCHMARK, "## The final's learners on the grid", "measure")
#: each learner's name on the page → its runs' policies in evidence/catchment_starts.csv
LEARNERS = {
    "TD-conj fr [gradient]": r"td_conj_fr(_s\d+)?",
    "TD-conj hs [gradient, dutch, ours]": r"td_conj_hs_dutch(_s\d+)?",
    "TD-conj hs [paper]": r"td_conj_hs_paper(_s\d+)?",
    "TD(0.95) [dutch]": r"sarsa_lambda_0\.95_dutch(_s\d+)?",
}
VERSUS = (
    ("TD-conj fr [gradient]", "TD(0.95) [dutch]"),  # the best of each, as the study ranks them
    ("TD-conj hs [gradient, dutch, ours]", "TD(0.95) [dutch]"),  # the hs, our traces
    ("TD-conj hs [paper]", "TD(0.95) [dutch]"),  # the paper's algorithm, the best TD(λ)
)


def learner_runs(name: str) -> list[ev.Starts]:
    return list(ev.grid_runs(LEARNERS[name]).values())


def versus_cells(a: str, b: str, m: ev.GridMeasure, rule=st.verdict) -> dict[str, list | str]:
    """One measure's cells: each learner's mean and interval, A − B, both tests' p over the
    per-run values and SPEC §6's verdict on "A is better"."""
    runs_a, runs_b = learner_runs(a), learner_runs(b)
    ci_a, ci_b = ev.learner_interval(runs_a, m), ev.learner_interval(runs_b, m)
    pair = ev.Pair(ev.per_run(runs_a, m.key), ev.per_run(runs_b, m.key), m.higher)
    return {
        a: list(ci_a),
        b: list(ci_b),
        "A − B": [ci_a[0] - ci_b[0]],
        "Welch p": [pair.welch],
        "Mann–Whitney p": [pair.mann_whitney],
        "A better?": pair.verdict(rule),
    }


def versus_problems(text: str, a: str, b: str, rule=st.verdict) -> list[str]:
    name, heading, first = GRID
    table = pg.find_table(text, heading, first, column=a)
    label = f'{name}, table "{heading}" ({a} vs {b})'
    names = [r[first] for r in table.rows]
    out = pg.missing_rows(label, names, [m.title for m in ev.MEASURES])
    for m in ev.MEASURES:
        row = next((r for r in table.rows if r[first] == m.title), None)
        if row is None:
            continue
        place = f'{label}, row "{m.title}"'
        for column, want in versus_cells(a, b, m, rule).items():
            if isinstance(want, str):
                if row[column] != want:
                    out.append(said(place, column, row[column], want))
            elif not pg.cell_agrees(row[column], want, p_values=column.endswith(" p")):
                out.append(cell(place, column, row[column], want))
    return out


@pytest.mark.parametrize("a,b", VERSUS, ids=["best of each", "dutch hs", "paper's hs"])
def test_the_grids_spec6_comparison_is_recomputed_from_its_starts(a, b):
    assert len(learner_runs(a)) >= 4 and len(learner_runs(b)) >= 4, "SPEC §6 needs several runs"
    problems = versus_problems(page(BENCHMARK), a, b)
    assert not problems, "\n".join(problems)


# -- benchmark.md: the levers (further comparisons, Holm over the arms) --------------------------

#: the levers tables: (heading, the tables' prefix in docs/evidence/: <prefix>_runs.csv and
#: <prefix>_starts.csv); each has its own baseline, its first arm, trained at the same commit
LEVER_TABLES = {
    "## The default's levers (0.3.0)": "levers",
    "## A neural Q and a flat α": "levers_q",
}
GOAL = ev.GridMeasure("train_goal", "training start: home ≤ 185 steps", True, True, (0.0, 1.0))


def lever_arms(prefix: str = "levers") -> dict[str, list[dict[str, str]]]:
    """<prefix>_runs.csv's rows by arm, in table order (the first arm is the baseline)."""
    arms: dict[str, list[dict[str, str]]] = {}
    for row in ev.read_csv(ev.EVIDENCE / f"{prefix}_runs.csv"):
        arms.setdefault(row["arm"], []).append(row)
    return arms


def lever_values(runs: list[dict[str, str]], m: ev.GridMeasure, prefix: str) -> np.ndarray:
    """An arm's per-run values: the grid measures from each run's own starts, the training-start
    goal as goal_homed / goal_episodes (levers.json)."""
    if m is GOAL:
        return np.array([int(r["goal_homed"]) / int(r["goal_episodes"]) for r in runs])
    starts = ev.grid_runs(".*", ev.EVIDENCE / f"{prefix}_starts.csv")
    return ev.per_run([starts[r["policy"]] for r in runs], m.key)


def lever_interval(runs: list[dict[str, str]], m: ev.GridMeasure, prefix: str) -> list[float]:
    """The table's interval: Wilson over the pooled training-start episodes for the goal, as on
    the grid otherwise (:func:`drift_evidence.learner_interval`)."""
    if m is GOAL:
        homed = sum(int(r["goal_homed"]) for r in runs)
        return list(st.wilson(homed, sum(int(r["goal_episodes"]) for r in runs)))
    starts = ev.grid_runs(".*", ev.EVIDENCE / f"{prefix}_starts.csv")
    return list(ev.learner_interval([starts[r["policy"]] for r in runs], m))


@functools.cache
def lever_rows(rule=st.verdict, prefix: str = "levers") -> dict[str, dict[str, list | str]]:
    """Per "measure | arm": the cells, each arm against the baseline, the p values
    Holm-corrected over the arms per measure and test, the verdict from the corrected ones."""
    arms = lever_arms(prefix)
    base, others = next(iter(arms)), list(arms)[1:]
    out = {}
    for m in (*ev.MEASURES, GOAL):
        y = lever_values(arms[base], m, prefix)
        pairs = [ev.Pair(lever_values(arms[a], m, prefix), y, m.higher) for a in others]
        welch = st.holm([p.welch for p in pairs])
        mwu = st.holm([p.mann_whitney for p in pairs])
        for arm, pair, w, u in zip(others, pairs, welch, mwu, strict=True):
            out[f"{m.title} | {arm}"] = {
                "arm: mean [95 % CI]": lever_interval(arms[arm], m, prefix),
                base: lever_interval(arms[base], m, prefix),
                f"arm − {base}": [pair.diff],
                "Welch p (Holm)": [pair.welch, w],
                "Mann–Whitney p (Holm)": [pair.mann_whitney, u],
                "arm better?": rule(w, u, pair.a_better),
            }
    return out


def levers_problems(
    text: str, rule=st.verdict, heading: str = "## The default's levers (0.3.0)"
) -> list[str]:
    name, first, prefix = BENCHMARK, "measure", LEVER_TABLES[heading]
    table = pg.find_table(text, heading, first)
    want = lever_rows(rule, prefix)
    names = [f"{r['measure']} | {r['arm']}" for r in table.rows]
    out = pg.missing_rows(f'{name}, table "{heading}"', names, list(want))
    for row, row_name in zip(table.rows, names, strict=True):
        place = where(name, table, row_name)
        if row_name not in want:
            out.append(f"{place}: an arm or measure {prefix}_runs.csv does not have")
            continue
        for column, value in want[row_name].items():
            if isinstance(value, str):
                if row[column] != value:
                    out.append(said(place, column, row[column], value))
            elif not pg.cell_agrees(row[column], value, p_values=column.endswith("(Holm)")):
                out.append(cell(place, column, row[column], value))
    return out


@pytest.mark.parametrize("heading", LEVER_TABLES)
def test_the_levers_table_is_recomputed_from_its_runs_and_starts(heading):
    problems = levers_problems(page(BENCHMARK), heading=heading)
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("prefix", LEVER_TABLES.values())
def test_each_lever_runs_measures_are_those_of_its_own_starts(prefix):
    """A levers table's per-run columns, against the same measures of each run's 100 starts."""
    starts = ev.grid_runs(".*", ev.EVIDENCE / f"{prefix}_starts.csv")
    for runs in lever_arms(prefix).values():
        for row in runs:
            assert len(starts[row["policy"]]) == 100, row["policy"]
            for m in ev.MEASURES:
                got = ev.run_measure(starts[row["policy"]], m.key)
                assert got == pytest.approx(float(row[m.key]), rel=1e-5), (row["policy"], m.key)
            goal = int(row["goal_homed"]) / int(row["goal_episodes"])
            assert goal == pytest.approx(float(row["train_goal"]), rel=1e-5), row["policy"]


# -- the checks fail where they must ---------------------------------------------------------------


def without_line(text: str, starts: str) -> str:
    """The page with its line that starts with ``starts`` removed (one line, in memory)."""
    lines = text.splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.startswith(starts)]
    assert len(hits) == 1, f"{len(hits)} lines start with {starts!r}"
    return "".join(lines[: hits[0]] + lines[hits[0] + 1 :])


def test_a_changed_cell_is_caught_and_named():
    text = page(RESULTS).replace("| 203 ± 2.0 |", "| 204 ± 2.0 |", 1)
    problems = answer_problems(text)
    assert problems == [
        f'{RESULTS}, table "## The answer", row "MountainCar | best of each", column "A ± 95 % CI":'
        " the page says '204 ± 2.0', the data give 202.9, 1.97"
    ]
    text = page(BENCHMARK).replace("| 0.85 [0.82, 0.88] | 0.15", "| 0.86 [0.82, 0.88] | 0.15", 1)
    assert len(catchment_problems(text)) == 1 and "return ratio" in catchment_problems(text)[0]


def test_a_deleted_row_is_caught_and_named():
    text = without_line(page(RESULTS), "| Acrobot | best of each | TD-conj fr [gradient] | TD(0.9)")
    assert answer_problems(text) == [
        f"{RESULTS}, table \"## The answer\": the row 'Acrobot | best of each' is missing"
    ]
    text = without_line(page(BENCHMARK), "| return ratio | strips4 |")
    assert levers_problems(text) == [
        f'{BENCHMARK}, table "## The default\'s levers (0.3.0)": the row '
        "'return ratio | strips4' is missing"
    ]
    text = without_line(page(BENCHMARK), "| TD-conj hs [paper], 4 runs |")
    assert catchment_problems(text) == [
        f"{BENCHMARK}, table \"## The answer\": the row 'TD-conj hs [paper], 4 runs' is missing"
    ]
    text = without_line(page(RESULTS), "| hs [paper] vs TD(0.5) |")
    assert share_problems(text) == [
        f"{RESULTS}, table \"## The answer\": the row 'hs [paper] vs TD(0.5)' is missing"
    ]


def welch_only(welch: float, mann_whitney: float, a_better: bool) -> str:
    """A wrong rule: SPEC §6's words from Welch's p alone."""
    return st.verdict(welch, welch, a_better)


def direction_blind(welch: float, mann_whitney: float, a_better: bool) -> str:
    """A wrong rule: "holds" wherever both tests are below 0.05, whichever learner is ahead."""
    return st.verdict(welch, mann_whitney, True)


def test_a_wrong_verdict_rule_is_caught():
    """The pages' verdicts need both tests and the direction: hs [gradient, dutch]'s first moves
    (Welch 0.039, Mann–Whitney 0.065) are "Welch only", the answer rows "reversed"."""
    hs = "TD-conj hs [gradient, dutch, ours]"
    assert versus_problems(page(BENCHMARK), hs, "TD(0.95) [dutch]", welch_only) == [
        f'{BENCHMARK}, table "## The final\'s learners on the grid" ({hs} vs TD(0.95) [dutch]), '
        'row "first-move angular error (°)", column "A better?": the page says \'Welch only\', '
        "the data give 'holds'"
    ]
    blind = answer_problems(page(RESULTS), rule=direction_blind)
    assert len(blind) == 10 and all("the data give 'holds'" in p for p in blind)


def test_the_verdict_rule_on_made_up_p_values():
    assert st.verdict(0.01, 0.02, True) == "holds"
    assert st.verdict(0.01, 0.02, False) == "reversed"
    assert st.verdict(0.04, 0.06, True) == "Welch only"
    assert st.verdict(0.06, 0.04, False) == "Mann–Whitney only"
    assert st.verdict(0.05, 0.05, True) == "not significant"  # p < 0.05, not ≤
    assert st.verdict(float("nan"), float("nan"), True) == "not significant"


def test_numbers_are_read_to_the_digits_shown():
    assert pg.number("8·10⁻¹²") == (8e-12, pytest.approx(5e-13))
    assert pg.number("+25.6") == (25.6, pytest.approx(0.05))
    assert pg.number("10⁶") == (1e6, 5e5)
    assert pg.number("2,860") == (2860.0, 5.0)  # a thousands comma: three significant digits
    assert pg.two_digits("0.4") == (0.4, pytest.approx(0.005))  # .2g drops the trailing zero
    with pytest.raises(ValueError, match="not a number"):
        pg.number("about 3")


# -- the recipes print the rows they recomputed ----------------------------------------------------


def fmt_p(p: float) -> str:
    if p >= 0.01:
        return f"{p:.2f}"
    if p >= 0.001:
        return f"{p:.3f}"
    mant, exp = f"{p:.0e}".split("e")
    return f"{mant}·10{str(int(exp)).translate(str.maketrans('0123456789-', '⁰¹²³⁴⁵⁶⁷⁸⁹⁻'))}"


def main() -> None:
    """The answer rows in the page's format, for the domains whose tables are in EVIDENCE."""
    table = pg.find_table(page(RESULTS), "## The answer", "domain")
    for r in table.rows:
        domain = pg.plain(r["domain"])
        if not (ev.EVIDENCE / f"{ev.DOMAINS[domain]}_final.csv").is_file():
            continue
        g = recompute(r)
        (a, a_half), (b, b_half) = g["A ± 95 % CI"], g["B ± 95 % CI"]
        print(
            f"{domain} | {pg.plain(r['comparison'])} | {expected_pair(r)} | "
            f"{a:.0f} ± {a_half:.1f} | {b:.0f} ± {b_half:.1f} | {g['A − B'][0]:+.3g} | "
            f"{fmt_p(g['Welch p'][0])} | {fmt_p(g['Mann–Whitney p'][0])} | {g[VERDICT]}"
        )


if __name__ == "__main__":
    main()
