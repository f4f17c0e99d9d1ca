"""The answer cannot drift from its data: every cell of docs/results.md's answer table (which
the README links to) is recomputed from the committed per-run tables (docs/evidence/).

Per row: A's and B's mean ± 95 % Student-t CI over runs, A − B, Welch's and Mann–Whitney's p,
the verdict by SPEC §6's rule ("holds" only at p < 0.05), and, for a "best" row, that A and B
are the best of their family on the *study* data (SPEC §6: the pairs are fixed before the final).
A number matches when it equals the recomputed one to the digits the page shows.

``python tests/test_results_drift.py`` prints the recomputed rows in the page's format, from
``$TORCH_HOMING_EVIDENCE`` if set (the recipes in scripts/reproduce/ do that with their tables).
"""

from __future__ import annotations

import csv
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from torch_homing.trainers import stats

ROOT = Path(__file__).resolve().parents[1]
#: the committed tables; a recipe points this at the tables it just made (scripts/reproduce/)
EVIDENCE = Path(os.environ.get("TORCH_HOMING_EVIDENCE", ROOT / "docs" / "evidence"))
DOMAINS = {"MountainCar": "mountaincar", "Acrobot": "acrobot", "homing world": "homing"}
VERDICT = '"TD-conj is better"'
SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")


# -- the committed tables --------------------------------------------------------------------------


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def final_runs(domain: str, label: str, key: str = "steps", tables: str = "") -> np.ndarray:
    """One measure of every run labelled ``label`` in the domain's final table (``tables``: the
    suffix of another set of tables, e.g. ``_recipe``)."""
    rows = read_csv(EVIDENCE / f"{DOMAINS[domain]}_final{tables}.csv")
    x = np.array([float(r[key]) for r in rows if r["algorithm"] == label])
    if len(x) == 0:
        labels = sorted({r["algorithm"] for r in rows})
        raise AssertionError(f"{domain}: no runs labelled {label!r}; the table has {labels}")
    return x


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
    rows = read_csv(EVIDENCE / f"{DOMAINS[domain]}_final{tables}.csv")
    finals = {study_label(r): r["algorithm"] for r in rows}
    scores = study_best(domain, tables)
    family = [k for k in finals if k[0].startswith("TD-conj") == conj and trace in (None, k[1])]
    return finals[max(family, key=lambda k: scores[k])]


# -- the page's numbers ----------------------------------------------------------------------------


def number(text: str) -> tuple[float, float]:
    """A page number and half a unit of its last digit: ``203`` → (203, 0.5), ``8·10⁻¹²`` →
    (8e-12, 5e-13), ``0.009`` → (0.009, 0.0005), ``2,860`` → (2860, 0.5)."""
    t = text.strip().replace(",", "").replace("−", "-").translate(SUPERSCRIPT)
    m = re.fullmatch(r"([+-]?\d+(?:\.(\d+))?)(?:·10(-?\d+))?", t)
    if not m:
        raise ValueError(f"not a number: {text!r}")
    exp = int(m.group(3) or 0)
    decimals = len(m.group(2) or "")
    return float(m.group(1)) * 10.0**exp, 0.5 * 10.0 ** (exp - decimals)


def mean_pm(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    mean, half = text.split("±")
    return number(mean), number(half)


def table(markdown: str, heading: str) -> list[dict[str, str]]:
    """The first markdown table after ``heading``, as dicts by header cell."""
    lines = markdown.split(heading, 1)[1].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    body = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        body.append([c.strip() for c in line.strip().strip("|").split("|")])
    header, rows = body[0], body[2:]
    return [dict(zip(header, row, strict=True)) for row in rows]


def plain(cell: str) -> str:
    return cell.replace("**", "").strip()


# -- recomputing a row -----------------------------------------------------------------------------


def recompute(row: dict[str, str], tables: str = "") -> dict[str, float | str]:
    domain = plain(row["domain"])
    a_label, b_label = plain(row["TD-conj (A)"]), plain(row["TD(λ) (B)"])
    x, y = final_runs(domain, a_label, tables=tables), final_runs(domain, b_label, tables=tables)
    ca, cb = stats.mean_ci(x), stats.mean_ci(y)
    welch, mwu = stats.welch_t_test(x, y), stats.mann_whitney_u(x, y)
    diff = ca.mean - cb.mean
    return {
        "a": ca.mean,
        "a_half": ca.half_width,
        "b": cb.mean,
        "b_half": cb.half_width,
        "diff": diff,
        "welch": welch.p_value,
        "mwu": mwu.p_value,
        "verdict": stats.verdict(welch.p_value, mwu.p_value, better=diff < 0),  # fewer steps
    }


def expected_pair(row: dict[str, str], tables: str = "") -> tuple[str, str]:
    """What the row's comparison says A and B must be: the best of each family on the study data,
    or the paper's hs and its control."""
    domain, what = plain(row["domain"]), plain(row["comparison"])
    trace = "accumulating" if "accumulating" in what else None
    if what.startswith("best of each"):
        return best_label(domain, True, trace, tables), best_label(domain, False, trace, tables)
    hs = "TD-conj hs [paper]"  # the paper's own: hs, accumulating traces, reading=paper
    if what.startswith("the paper's hs"):
        return hs, best_label(domain, False, None, tables)
    if what.startswith("hs vs its TD(0.5) control"):
        return hs, "TD(0.5)"  # the same (accumulating) traces, the gradient reading
    raise AssertionError(f"{domain}: a comparison the test does not know: {what!r}")


def mismatches(row: dict[str, str], tables: str = "") -> list[str]:
    got = recompute(row, tables)
    out = []

    def check(column: str, text: str, value: float) -> None:
        shown, tol = number(text)
        if not math.isclose(shown, value, abs_tol=tol * 1.0001):
            out.append(f"{column}: the page says {text}, the data give {value:.4g}")

    (a, a_half), (b, b_half) = mean_pm(row["A ± 95 % CI"]), mean_pm(row["B ± 95 % CI"])
    for column, (shown, tol), value in (
        ("A", a, got["a"]),
        ("A's CI", a_half, got["a_half"]),
        ("B", b, got["b"]),
        ("B's CI", b_half, got["b_half"]),
    ):
        if not math.isclose(shown, value, abs_tol=tol * 1.0001):
            out.append(f"{column}: the page says {shown:g}, the data give {value:.4g}")
    check("A − B", row["A − B"], got["diff"])
    check("Welch p", row["Welch p"], got["welch"])
    check("Mann–Whitney p", row["Mann–Whitney p"], got["mwu"])
    verdict = plain(row[VERDICT])
    if verdict != got["verdict"]:
        out.append(f"verdict: the page says {verdict!r}, SPEC §6 gives {got['verdict']!r}")
    want_a, want_b = expected_pair(row, tables)
    for column, want in (("TD-conj (A)", want_a), ("TD(λ) (B)", want_b)):
        if plain(row[column]) != want:
            out.append(f"{column}: the page names {plain(row[column])!r}, the study picks {want!r}")
    return out


def answer_rows(page: Path, heading: str) -> list[dict[str, str]]:
    return table(page.read_text(), heading)


PAGES = [(ROOT / "docs" / "results.md", "## The answer")]  # (the README links to it)
#: the MountainCar recipe run from scratch on another CPU: its rows and its own tables
RECIPE = (ROOT / "docs" / "results.md", "**The MountainCar recipe run from scratch**", "_recipe")


@pytest.mark.parametrize("page,heading", PAGES, ids=["results.md"])
def test_every_answer_cell_is_recomputed_from_the_committed_tables(page, heading):
    rows = answer_rows(page, heading)
    assert {plain(r["domain"]) for r in rows} == set(DOMAINS), "an answer row per domain"
    problems = [
        f"{plain(r['domain'])}, {plain(r['comparison'])}: {m}" for r in rows for m in mismatches(r)
    ]
    assert not problems, "\n".join(problems)


@pytest.mark.skipif("TORCH_HOMING_EVIDENCE" in os.environ, reason="the committed tables only")
def test_the_recipe_rows_are_recomputed_from_the_recipes_tables():
    page, heading, tables = RECIPE
    rows = answer_rows(page, heading)
    assert [plain(r["domain"]) for r in rows] == ["MountainCar"] * 4
    problems = [f"{plain(r['comparison'])}: {m}" for r in rows for m in mismatches(r, tables)]
    assert not problems, "\n".join(problems)


def test_a_changed_cell_is_caught():
    rows = answer_rows(*PAGES[0])
    row = dict(rows[0])
    mean, half = row["A ± 95 % CI"].split("±")
    row["A ± 95 % CI"] = f"{float(number(mean)[0]) + 1:g} ±{half}"
    assert any(m.startswith("A:") for m in mismatches(row))
    row = dict(rows[0], **{VERDICT: "**holds**"})
    assert any(m.startswith("verdict") for m in mismatches(row))


def test_numbers_are_read_to_the_digits_shown():
    assert number("8·10⁻¹²") == (8e-12, pytest.approx(5e-13))
    assert number("+25.6") == (25.6, pytest.approx(0.05))
    assert number("2,860") == (2860.0, 0.5)
    with pytest.raises(ValueError, match="not a number"):
        number("about 3")


def fmt_p(p: float) -> str:
    if p >= 0.01:
        return f"{p:.2f}"
    if p >= 0.001:
        return f"{p:.3f}"
    mant, exp = f"{p:.0e}".split("e")
    return f"{mant}·10{str(int(exp)).translate(str.maketrans('0123456789-', '⁰¹²³⁴⁵⁶⁷⁸⁹⁻'))}"


if __name__ == "__main__":  # the rows in the page's format, to write or check the page by eye
    for r in answer_rows(*PAGES[0]):
        if not (EVIDENCE / f"{DOMAINS[plain(r['domain'])]}_final.csv").is_file():
            continue
        g = recompute(r)
        print(
            plain(r["domain"]),
            "|",
            plain(r["comparison"]),
            "|",
            expected_pair(r),
            "|",
            f"{g['a']:.0f} ± {g['a_half']:.1f} | {g['b']:.0f} ± {g['b_half']:.1f} | "
            f"{g['diff']:+.3g} | {fmt_p(g['welch'])} | {fmt_p(g['mwu'])} | {g['verdict']}",
        )


# -- the benchmark's catchment rows (docs/benchmark.md, which alone shows the grid) ---------------

#: a page row's policy (the start of its first cell) → its rows in evidence/catchment_starts.csv
CATCHMENT_POLICIES = {
    "TD-conj hs [gradient, dutch, ours], 6 runs": r"td_conj_hs_dutch(_s\d+)?",
    "TD-conj hs [paper], 4 runs": r"td_conj_hs_paper(_s\d+)?",
    "TD-conj fr [gradient], 4 runs": r"td_conj_fr(_s\d+)?",
    "TD(0.95) [dutch], 6 runs": r"sarsa_lambda_0\.95_dutch(_s\d+)?",
    "TD-conj hs [gradient, dutch, ours]": "td_conj_hs_dutch",
    "TD(0.95) [dutch]": "sarsa_lambda_0\\.95_dutch",
    "*probe*: fit to the oracle's **actions**, whole view": "imitate_actions_s1",
    "*probe*: fit to the oracle's **actions**, 4 strips": "imitate_actions_s4",
    "*probe*: fit to the oracle's **action values**, whole view": "imitate_values_s1",
    "*probe*: fit to the oracle's **action values**, 4 strips": "imitate_values_s4",
    "flagship (the default): run 0": "flagship_run0",
    "flagship: run 1": "flagship_run1",
    "flagship: the mean θ": "flagship_mean_theta",
    "flagship, **300 episodes**": "flagship_300_episodes_run0",
    "flagship, **λ = 0.9**": "flagship_lambda0.9_run1",
    "flagship, **λ = 0.8**": "flagship_lambda0.8_run1",
    "flagship, **ε₀ = 0**": "flagship_greedy_run0",
    "flagship, **α nearly constant**": "flagship_alpha_flat_run1",
}
#: rows measured before per-start tables were kept: quoted from their runs' catchment.json
CATCHMENT_NOT_KEPT = (
    "shortest route (oracle",
    "image-difference run-and-tumble",
    "flagship, **4 strips**",
)
CATCHMENT_PAGES = [(ROOT / "docs" / "benchmark.md", "## The answer")]


def catchment_cells(policy: str) -> dict[str, str]:
    """The page's cells of ``policy`` (a name, or a pattern whose runs' starts are pooled),
    recomputed from its per-start rows."""
    from torch_homing.trainers.catchment import summarise

    s = summarise([row for run in catchment_runs(policy) for row in run])

    def iv(key: str, digits: int) -> str:
        lo, hi = s[f"{key}_ci"]
        return f"{s[key]:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"

    return {
        "return ratio": iv("return_ratio", 2),
        "home within 1.25 × shortest": iv("within_125", 2),
        "median route efficiency": iv("median_efficiency", 2),
        "first-move angular error (°)": iv("angular_error_deg", 0),
        "median steps home": f"{s['median_steps_home']:.0f}",
    }


@pytest.mark.parametrize("page,heading", CATCHMENT_PAGES, ids=["benchmark.md"])
def test_every_catchment_cell_is_recomputed_from_its_starts(page, heading):
    problems, checked = [], 0
    for row in table(page.read_text(), heading):
        name = row["policy"]
        policy = next((v for k, v in CATCHMENT_POLICIES.items() if name.startswith(k)), None)
        if policy is None:
            assert any(k in name for k in CATCHMENT_NOT_KEPT), f"a row with no data: {name!r}"
            continue
        checked += 1
        for column, want in catchment_cells(policy).items():
            if column in row and row[column] != want:
                problems.append(f"{name[:40]}… {column}: the page says {row[column]}, data {want}")
    assert checked >= 4 and not problems, "\n".join(problems)


#: the grid's SPEC §6 comparisons (A against B): each learner's name on the pages → its runs'
#: policies in evidence/catchment_starts.csv (the seed-1000 run, then one policy per seed)
CATCHMENT_LEARNERS = {
    "TD-conj fr [gradient]": r"td_conj_fr(_s\d+)?",
    "TD-conj hs [gradient, dutch, ours]": r"td_conj_hs_dutch(_s\d+)?",
    "TD-conj hs [paper]": r"td_conj_hs_paper(_s\d+)?",
    "TD(0.95) [dutch]": r"sarsa_lambda_0\.95_dutch(_s\d+)?",
}
CATCHMENT_VERSUS = [
    ("TD-conj fr [gradient]", "TD(0.95) [dutch]"),  # the best of each, as the study ranks them
    ("TD-conj hs [gradient, dutch, ours]", "TD(0.95) [dutch]"),  # the issue's hs, our traces
    ("TD-conj hs [paper]", "TD(0.95) [dutch]"),  # the paper's algorithm, the best TD(λ)
]


def catchment_runs(pattern: str) -> list[list[dict[str, float]]]:
    """Every run of the policies matching ``pattern``: its per-start rows, in table order."""
    runs: dict[str, list[dict[str, float]]] = {}
    for r in read_csv(ROOT / "docs" / "evidence" / "catchment_starts.csv"):
        if re.fullmatch(pattern, r["policy"]):
            runs.setdefault(r["policy"], []).append(
                {k: float(v) for k, v in r.items() if k != "policy"}
            )
    return list(runs.values())


@pytest.mark.parametrize("page", ["benchmark.md"])
@pytest.mark.parametrize("a,b", CATCHMENT_VERSUS, ids=["best of each", "dutch hs", "paper's hs"])
def test_the_grids_spec6_comparison_is_recomputed_from_its_starts(page, a, b):
    from torch_homing.trainers.report import catchment_versus as cv

    runs_a, runs_b = catchment_runs(CATCHMENT_LEARNERS[a]), catchment_runs(CATCHMENT_LEARNERS[b])
    assert len(runs_a) >= 4 and len(runs_b) >= 4, "SPEC §6 on the grid needs several runs each"
    want = cv.markdown(cv.versus(runs_a, runs_b), a, b)
    text = (ROOT / "docs" / page).read_text()
    assert want in text, f"docs/{page} lacks the recomputed comparison:\n{want}"


def test_the_discounted_probes_quoted_are_their_data():
    text = (ROOT / "docs" / "benchmark.md").read_text()
    for policy in ("imitate_values_s1_gamma0.98", "imitate_values_s1_gamma0.9"):
        cells = catchment_cells(policy)
        for column in ("return ratio", "median route efficiency"):
            assert cells[column] in text, f"{policy}: {column} {cells[column]} is not on the page"


def levers_tables() -> tuple[list[dict[str, str]], list[dict[str, str]]]:
    """The homing levers' per-run table and per-start table (scripts/reproduce/homing_levers.sh)."""
    return read_csv(EVIDENCE / "levers_runs.csv"), read_csv(EVIDENCE / "levers_starts.csv")


def test_the_levers_table_is_recomputed_from_its_runs_and_starts():
    from torch_homing.trainers.report import catchment_versus as cv
    from torch_homing.trainers.report import levers

    runs, starts = levers_tables()
    arms = levers.arms_from_tables(runs, starts)
    assert arms[0].name == "starts_train" and all(len(a.grids) >= 4 for a in arms)
    for row in runs:  # each run's numbers are those of its own starts
        mine = [
            {k: float(v) for k, v in s.items() if k != "policy"}
            for s in starts
            if s["policy"] == row["policy"]
        ]
        assert len(mine) == 100, row["policy"]
        for m in cv.MEASURES:
            got = cv.per_run([mine], m.key)[0]
            assert got == pytest.approx(float(row[m.key]), rel=1e-5), (row["policy"], m.key)
    want = levers.markdown(levers.compare(arms), arms)
    text = (ROOT / "docs" / "benchmark.md").read_text()
    assert want in text, f"docs/benchmark.md lacks the recomputed levers table:\n{want}"
