"""The numbers in the pages' prose cannot drift from their data either.

README.md, docs/results.md and docs/benchmark.md quote numbers in paragraphs, list items and the
tables test_results_drift.py does not check (results.md's claims and method tables). Each such
number is

- **recomputed**: :data:`REGISTRY` holds (page, the exact quoted text, a function of
  docs/evidence/ giving the text's numbers in order, and any word it must say, e.g. a verdict);
- or **allowlisted**: :data:`ALLOWLIST` holds (page, the exact text, why it is no data: a
  setting, a design constant, the paper's figure, a citation, a version, an issue) — or, for a
  number that no committed row backs, the reason "UNVERIFIED: no committed row", so it shows.

The completeness test reads every number of those pages outside code blocks (names such as
TD(0.9), SPEC §6 or eq. 54 are no numbers; tables test_results_drift.py checks are left to it)
and fails on one that neither covers: a new number in prose must come with its data or its
reason. A quote that is no longer on its page fails too, with what the data give. Spelled-out
counts ("twelve", "seven") are checked where a quote holds one, but the scan reads digits only.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tests import drift_evidence as ev
from tests import drift_pages as pg
from tests import independent_stats as st
from tests import test_results_drift as checked

README, RESULTS, BENCHMARK = "README.md", "docs/results.md", "docs/benchmark.md"
PAGES = (README, RESULTS, BENCHMARK)
MC, AC, HW = "MountainCar", "Acrobot", "homing world"
HS_PAPER, HS_GRAD = "TD-conj hs [paper]", "TD-conj hs [gradient]"
HS_DUTCH = "TD-conj hs [gradient, dutch, ours]"
FR_GRAD = "TD-conj fr [gradient]"
WORDS = dict(
    two=2, three=3, four=4, five=5, six=6, seven=7, eight=8, nine=9, ten=10, eleven=11, twelve=12
)


@dataclass(frozen=True)
class Quote:
    """A number-carrying text on a page and what the data say it must be: numbers in the order
    the text has them (those an allowlisted text inside it excuses left out), and words (str)
    the text must contain."""

    page: str
    text: str
    data: Callable[[], list]


@dataclass(frozen=True)
class Allowed:
    """A text whose numbers are no data, and why (the reason starts with its category)."""

    page: str
    text: str
    reason: str


# -- what the data say (docs/evidence/, tests/independent_stats.py) -------------------------------


def mean(domain: str, label: str, key: str = "steps") -> float:
    return float(ev.final_runs(domain, label, key).mean())


def ci(domain: str, label: str, key: str = "steps", scale: float = 1.0) -> list[float]:
    """[mean, 95 % half-width] over the runs of a per-run column (× ``scale``: 100 for %)."""
    return list(st.mean_ci(scale * ev.final_runs(domain, label, key)))


def pair(domain: str, a: str, b: str, key: str = "steps") -> ev.Pair:
    return ev.final_pair(domain, a, b, key)


def means_p(domain: str, a: str, b: str, key: str = "steps") -> list[float]:
    """Both means and Welch's p, as in "A vs B, p = …"."""
    p = pair(domain, a, b, key)
    return [p.a.mean(), p.b.mean(), p.welch]


def cis_p(domain: str, a: str, b: str, key: str = "steps") -> list[float]:
    """Both means with their CI half-widths and Welch's p, as in "A ± CI against B ± CI, p =
    …"."""
    return [*ci(domain, a, key), *ci(domain, b, key), pair(domain, a, b, key).welch]


def low_high(values) -> list[float]:
    """The lowest and the highest: a range "a–b" on the page."""
    values = list(values)
    return [min(values), max(values)]


def the(values, what: str):
    """The one value all of ``values`` share (a count the page states once for all)."""
    values = set(values)
    assert len(values) == 1, f"{what}: not one value but {sorted(values)}"
    return values.pop()


def runs_per_learner(domain: str) -> int:
    return the((len(ev.final_runs(domain, x)) for x in ev.final_labels(domain)), domain)


def conj_labels(domain: str) -> list[str]:
    return [x for x in ev.final_labels(domain) if x.startswith("TD-conj")]


def fixed_labels(domain: str, trace: str) -> list[str]:
    """The final's TD(λ) learners of one trace kind ("[dutch]" in the label, or not)."""
    fixed = [x for x in ev.final_labels(domain) if not x.startswith("TD-conj")]
    return [x for x in fixed if ("[dutch]" in x) == (trace == "dutch")]


def slowest(labels: list[str], domain: str) -> str:
    return max(labels, key=lambda x: mean(domain, x))


def fastest(labels: list[str], domain: str) -> str:
    return min(labels, key=lambda x: mean(domain, x))


def as_said(value: str, page_words: dict[str, str]) -> str:
    """The page's words for a verdict or a fact (``page_words``: the data's word → the page's);
    any other value stays as it is, and fails as a word the page does not say."""
    return page_words.get(value, value)


def every(words: list[str], word: str) -> str:
    """``word`` where every comparison gives it, else the ones that do not."""
    others = [w for w in words if w != word]
    return word if not others else f"{word} but {others}"


def lam(label: str) -> float:
    return float(re.match(r"TD\(([0-9.]+)\)", label).group(1))


# results.md --------------------------------------------------------------------------------------


def mc_gap_to_every_conj() -> list[float]:
    """TD(0.9) [dutch] is ahead of every TD-conj learner by at least this much."""
    best = mean(MC, "TD(0.9) [dutch]")
    return [min(mean(MC, x) for x in conj_labels(MC)) - best]


def homing_shares(label: str, start: str, key: str = "within_185") -> np.ndarray:
    return ev.final_runs(HW, label, f"eval_{start}_{key}")


def homing_range(start: str) -> list[float]:
    """The lowest and highest learner's share (%) home within 185 steps from ``start``."""
    return low_high(100 * homing_shares(x, start).mean() for x in ev.final_labels(HW))


def hs_home_from_the_training_start() -> list:
    """hs [paper] against TD(0.95) [dutch]: the share of episodes home at all (any steps)."""
    p = ev.Pair(
        homing_shares(HS_PAPER, "train_start", "home"),
        homing_shares("TD(0.95) [dutch]", "train_start", "home"),
        higher=True,
    )
    return [p.a.mean(), p.b.mean(), as_said(p.verdict(), {"reversed": "less often"})]


def pooled_episodes() -> int:
    """Evaluation episodes per learner and start, pooled over its runs."""
    sums = [
        ev.final_runs(HW, x, f"eval_{s}_episodes").sum()
        for x in ev.final_labels(HW)
        for s in checked.STARTS.values()
    ]
    return the(sums, "pooled evaluation episodes")


def hs_after_learning_against_its_control() -> list:
    """hs [paper] against TD(0.5), home within 185 steps from each start: the verdicts, and
    the lowest and highest Welch p."""
    pairs = [
        ev.Pair(homing_shares(HS_PAPER, s), homing_shares("TD(0.5)", s), higher=True)
        for s in checked.STARTS.values()
    ]
    p = [x.welch for x in pairs]
    return [every([x.verdict() for x in pairs], "not significant"), min(p), max(p)]


def verdicts(domain: str, pairs: list[tuple[str, str]], key: str = "steps") -> list[str]:
    return [pair(domain, a, b, key).verdict() for a, b in pairs]


def oob(domain: str, label: str) -> list[float]:
    """The share (%) of steps whose raw λ left [0, 1]: mean and 95 % half-width over runs."""
    return ci(domain, label, "lambda_oob_steps", 100)


def oob_range(domain: str, form: str) -> list[float]:
    return low_high(oob(domain, x)[0] for x in conj_labels(domain) if f" {form} [" in x)


def td9_against(lams: list[str], trace: str) -> list[str]:
    tag = " [dutch]" if trace == "dutch" else ""
    return verdicts(MC, [(f"TD(0.9){tag}", f"TD({x}){tag}") for x in lams])


def best_fixed(domain: str, trace: str) -> str:
    """The TD(λ) of one trace kind with the fewest steps per episode, named as the page does."""
    return fastest(fixed_labels(domain, trace), domain).replace(" [dutch]", "")


def homing_lams_like_the_best() -> list:
    """The homing TD(λ)s: the best λ by mean, then every λ (with it) whose comparison with the
    best is not significant, and the verdict of each pair of those."""
    fixed = fixed_labels(HW, "dutch")
    best = fastest(fixed, HW)
    close = sorted(
        x for x in fixed if x == best or pair(HW, x, best).verdict() == "not significant"
    )
    pairs = [(a, b) for i, a in enumerate(close) for b in close[i + 1 :]]
    return [every(verdicts(HW, pairs), "not significant"), lam(best), *sorted(map(lam, close))]


def dtheta_claims() -> list:
    """hs [paper] changes θ less than the best TD(λ) and more than TD(0) (Σ|Δθ| per episode),
    and by how many times TD(0)'s."""
    against = verdicts(
        HW, [(HS_PAPER, "TD(0.95) [dutch]"), (HS_PAPER, "TD(0) [dutch]")], "sum_abs_dtheta"
    )
    return [
        *against,
        mean(HW, HS_PAPER, "sum_abs_dtheta") / mean(HW, "TD(0) [dutch]", "sum_abs_dtheta"),
    ]


def study_lams() -> list[float]:
    """The λ of the TD(λ) in both classic studies."""
    lams = [
        {
            float(r["algorithm"][3:-1])
            for r in ev.read_csv(ev.EVIDENCE / f"{d}_study.csv")
            if r["algorithm"].startswith("TD(")
        }
        for d in ("mountaincar", "acrobot")
    ]
    return sorted(the(map(frozenset, lams), "the studies' λ"))


def study_jobs() -> int:
    """(algorithm, trace) pairs of the classic studies."""
    jobs = [
        {(r["algorithm"], r["trace"]) for r in ev.read_csv(ev.EVIDENCE / f"{d}_study.csv")}
        for d in ("mountaincar", "acrobot")
    ]
    return the(map(len, jobs), "the studies' jobs")


def study_grid(domain: str) -> list[float]:
    """A classic study's α₀ grid (how many, the smallest, the largest), its runs per α₀, and
    the final's learners and runs per learner."""
    rows = ev.read_csv(ev.EVIDENCE / f"{ev.DOMAINS[domain]}_study.csv")
    alphas = sorted({float(r["alpha0"]) for r in rows})
    runs = the((int(r["runs"]) + int(r["diverged"]) for r in rows), "runs per α₀")
    return [
        len(alphas),
        alphas[0],
        alphas[-1],
        runs,
        len(ev.final_labels(domain)),
        runs_per_learner(domain),
    ]


def homing_study(table: str) -> list[int]:
    """A homing study's α₀ (how many) and its runs per α₀."""
    rows = ev.read_csv(ev.EVIDENCE / f"{table}.csv")
    runs = the((int(r["runs"]) + int(r["diverged"]) for r in rows), "runs per α₀")
    return [len({r["alpha0"] for r in rows}), runs]


def recipe_bits() -> list:
    """The recipe's final against the answer's: the same α₀ for every run, and how many runs
    gave the same steps per episode to the last digit written."""
    a, b = ev.final_rows(MC), ev.final_rows(MC, "_recipe")
    key = {(r["algorithm"], r["run"]): r for r in b}
    same_alpha = all(r["alpha0"] == key[(r["algorithm"], r["run"])]["alpha0"] for r in a)
    same = sum(r["steps"] == key[(r["algorithm"], r["run"])]["steps"] for r in a)
    return ["the same α₀" if same_alpha else "other α₀", same, len(a)]


def accumulating_only_rows() -> list:
    """The answer's accumulating-only MountainCar row on both machines: A − B, Welch p,
    verdict."""
    out = []
    for tables in ("", "_recipe"):
        p = ev.final_pair(MC, FR_GRAD, "TD(0.9)", tables=tables)
        out += [p.diff, p.welch, p.verdict()]
    return out


def fr_theta() -> dict[str, np.ndarray]:
    """fr [gradient]'s runs in the homing final: largest |θ| at the end, peak Σ|Δθ| over the
    last 50 episodes' mean, steps per episode."""
    return {
        k: ev.final_runs(HW, FR_GRAD, k)
        for k in ("theta_extent", "dtheta_peak_over_last50", "steps")
    }


def order(x: float) -> float:
    """The power of ten at or below x: "10⁶–10¹³" names orders of magnitude."""
    return 10.0 ** math.floor(math.log10(x))


def fr_extents() -> list[float]:
    """How many of fr's runs reach |θ| ≥ 10⁶, of how many, their orders of magnitude, every
    other learner's range, and fr's peak-over-last-50 range."""
    fr = fr_theta()
    big = fr["theta_extent"][fr["theta_extent"] >= 1e6]
    others = [
        e for x in ev.final_labels(HW) if x != FR_GRAD for e in ev.final_runs(HW, x, "theta_extent")
    ]
    peak = fr["dtheta_peak_over_last50"]
    return [
        len(big),
        len(fr["theta_extent"]),
        order(big.min()),
        order(big.max()),
        min(others),
        max(others),
        peak.min(),
        peak.max(),
    ]


def fr_diverged_runs() -> list[int]:
    """fr's runs past the study's rule, max |θ| > 10¹²."""
    return list(np.flatnonzero(fr_theta()["theta_extent"] > 1e12))


def fr_alphas() -> list[float]:
    """fr's α₀ in the final, and the study α₀ at which its runs diverged."""
    final = the(ev.final_runs(HW, FR_GRAD, "alpha0"), "fr's α₀")
    study = ev.read_csv(ev.EVIDENCE / "homing_study.csv")
    diverged = [
        float(r["alpha0"])
        for r in study
        if r["algorithm"] == FR_GRAD and int(r["diverged"]) and r["measure"] == "steps"
    ]
    return [final, the(diverged, "fr's diverged α₀")]


def fr_smallest_theta() -> list[float]:
    """fr's runs below |θ| 10⁶ (how many, their steps in order of θ), the others' range."""
    fr = fr_theta()
    small = fr["theta_extent"] < 1e6
    steps = fr["steps"][small][np.argsort(fr["theta_extent"][small])]
    rest = fr["steps"][~small]
    return [int(small.sum()), *steps, rest.min(), rest.max()]


def reduced_study_flat() -> list[float]:
    """The reduced homing study at each (algorithm, trace)'s best α₀ (by return): the range of
    its steps per episode, how many best α₀ sit at an end of the grid; the 150-episode study's
    runs per α₀."""
    rows = ev.read_csv(ev.EVIDENCE / "homing_study_reduced.csv")
    alphas = sorted({float(r["alpha0"]) for r in rows})
    best: dict[tuple[str, str], dict[str, str]] = {}
    for r in rows:
        k = (r["algorithm"], r["trace"])
        if r["measure"] == "return" and not int(r["diverged"]):
            if k not in best or float(r["mean"]) > float(best[k]["mean"]):
                best[k] = r
    steps = {
        (r["algorithm"], r["trace"], r["alpha0"]): float(r["mean"])
        for r in rows
        if r["measure"] == "steps"
    }
    at_best = [steps[(*k, r["alpha0"])] for k, r in best.items()]
    edge = sum(float(r["alpha0"]) in (alphas[0], alphas[-1]) for r in best.values())
    return [min(at_best), max(at_best), edge, homing_study("homing_study")[1]]


# benchmark.md ------------------------------------------------------------------------------------


def pooled(name: str, key: str) -> tuple[float, float, float]:
    """A learner's (or a policy pattern's) measure over its starts pooled across runs."""
    pattern = checked.LEARNERS.get(name, name)
    starts = [s for run in ev.grid_runs(pattern).values() for s in run]
    return ev.pooled_interval(starts, next(m for m in ev.MEASURES if m.key == key))


def grid_versus(a: str, key: str) -> ev.Pair:
    """A learner against TD(0.95) [dutch] on one grid measure, the run as the unit."""
    m = next(m for m in ev.MEASURES if m.key == key)
    runs = [ev.per_run(checked.learner_runs(x), key) for x in (a, "TD(0.95) [dutch]")]
    return ev.Pair(*runs, higher=m.higher)


def further_return_ratio() -> list:
    """The page's further comparisons against TD(0.95) (the pairs but the fixed fr one): their
    number, and hs [gradient, dutch]'s Holm-corrected p over them and the verdict."""
    further = [a for a, _ in checked.VERSUS if a != FR_GRAD]
    pairs = [grid_versus(a, "return_ratio") for a in further]
    welch, mwu = st.holm([p.welch for p in pairs]), st.holm([p.mann_whitney for p in pairs])
    i = further.index(HS_DUTCH)
    return [len(further), welch[i], mwu[i], st.verdict(welch[i], mwu[i], pairs[i].a_better)]


def learner_runs_count(*names: str) -> list[int]:
    return [len(checked.learner_runs(x)) for x in names]


def the_grid() -> list[float]:
    """The grid every policy ran: its starts, spacing (cm), headings and step limit."""
    runs = ev.grid_runs(".*")
    starts = the(map(len, runs.values()), "starts per run")
    xs = sorted({s["x"] for run in runs.values() for s in run})
    spacing = the((round(b - a, 6) for a, b in zip(xs, xs[1:], strict=False)), "spacing")
    headings = the((len({s["yaw_deg"] for s in run}) for run in runs.values()), "headings")
    steps = max(s["steps"] for run in runs.values() for s in run)
    return [starts, 100 * spacing, headings, steps]


def largest_lever() -> list:
    """The arm with the largest return ratio, against the baseline, and its verdict."""
    arms = list(checked.lever_arms())
    rows = {a: checked.lever_rows()[f"return ratio | {a}"] for a in arms[1:]}
    top = max(rows, key=lambda a: rows[a]["arm: mean [95 % CI]"][0])
    cells = rows[top]
    largest = "the largest" if top == "strips4" else f"largest is {top}"  # "4 strips, the largest"
    return [largest, cells["arm: mean [95 % CI]"][0], cells[arms[0]][0], cells["arm better?"]]


def fewer_starts() -> list[float]:
    """Random starts and the curriculum against training at the training start: return ratio,
    and the Holm-corrected Welch / Mann–Whitney p."""
    r, c = (
        checked.lever_rows()[f"return ratio | {a}"] for a in ("starts_random", "starts_curriculum")
    )
    base = r["starts_train"][0]
    return [
        r["arm: mean [95 % CI]"][0],
        c["arm: mean [95 % CI]"][0],
        base,
        r["Welch p (Holm)"][1],
        r["Mann–Whitney p (Holm)"][1],
        c["Welch p (Holm)"][1],
        c["Mann–Whitney p (Holm)"][1],
    ]


def lever_seeds(prefix: str = "levers") -> list[int]:
    return sorted(
        {
            int(re.search(r"_s(\d+)_run", r["policy"]).group(1))
            for rows in checked.lever_arms(prefix).values()
            for r in rows
        }
    )


def q_baseline_spread() -> list[float]:
    """The lowest and highest return ratio of levers_q's baseline runs."""
    return low_high(
        float(r["return_ratio"]) for r in checked.lever_arms("levers_q")["starts_train"]
    )


def runs_per_job(prefix: str = "levers") -> int:
    jobs: dict[str, int] = {}
    for rows in checked.lever_arms(prefix).values():
        for r in rows:
            job = r["policy"].rsplit("_run", 1)[0]
            jobs[job] = jobs.get(job, 0) + 1
    return the(jobs.values(), "runs per lever job")


def goal_episodes() -> list[int]:
    return low_high(int(r["goal_episodes"]) for rows in checked.lever_arms().values() for r in rows)


# -- the registry: each quoted number and what the data give ---------------------------------------

R, B = RESULTS, BENCHMARK
REGISTRY = [
    # results.md: the answer's paragraphs
    Quote(R, "by 25.6 or more steps per episode", mc_gap_to_every_conj),
    Quote(
        R,
        "[gradient] and TD(0.9) differ by 3 steps: not significant",
        lambda: [pair(MC, FR_GRAD, "TD(0.9)").diff, pair(MC, FR_GRAD, "TD(0.9)").verdict()],
    ),
    Quote(
        R,
        "The paper's hs is the slowest of the 24 learners",
        lambda: [
            as_said(slowest(ev.final_labels(MC), MC), {HS_PAPER: "paper's hs"}),
            len(ev.final_labels(MC)),
        ],
    ),
    Quote(
        R,
        "The twelve TD-conj learners take 185–198 steps per episode",
        lambda: [len(conj_labels(AC)), *low_high(mean(AC, x) for x in conj_labels(AC))],
    ),
    Quote(R, "the paper's hs has mean λ_t 0.47", lambda: [mean(AC, HS_PAPER, "lambda_mean")]),
    Quote(
        R,
        "All swing up in 92–98 % of their episodes",
        lambda: low_high(100 * mean(AC, x, "success") for x in ev.final_labels(AC)),
    ),
    Quote(
        R,
        "The paper's hs is the slowest TD-conj, with mean λ_t 0.52",
        lambda: [
            as_said(slowest(conj_labels(HW), HW), {HS_PAPER: "paper's hs"}),
            mean(HW, HS_PAPER, "lambda_mean"),
        ],
    ),
    Quote(
        R,
        "the paper's hs homes less often from the training start than TD(0.95) (0.53 against 0.88",
        hs_home_from_the_training_start,
    ),
    Quote(
        R,
        "in 21–37 % of its evaluation episodes; from the training start in 1–17 %",
        lambda: [*homing_range("random_start"), *homing_range("train_start")],
    ),
    Quote(R, "A share below is of 100 pooled evaluation episodes", lambda: [pooled_episodes()]),
    Quote(R, "p is Welch's over the ten per-run shares", lambda: [runs_per_learner(HW)]),
    # results.md: the paper's other claims
    Quote(R, "MountainCar (30 runs)", lambda: [runs_per_learner(MC)]),
    Quote(R, "Acrobot (30 runs)", lambda: [runs_per_learner(AC)]),
    Quote(R, "homing world (10 runs)", lambda: [runs_per_learner(HW)]),
    Quote(
        R,
        "hs is significantly worse than TD(0.5) with either trace kind",
        lambda: [
            every(
                verdicts(MC, [(HS_GRAD, "TD(0.5)"), (HS_DUTCH, "TD(0.5) [dutch]")]), "reversed"
            ).replace("reversed", "significantly worse")
        ],
    ),
    Quote(R, "Accumulating: 225 vs 212, p = 1·10⁻¹⁴", lambda: means_p(MC, HS_GRAD, "TD(0.5)")),
    Quote(R, "Dutch: 216 vs 203, p = 4·10⁻¹⁴", lambda: means_p(MC, HS_DUTCH, "TD(0.5) [dutch]")),
    Quote(R, "Paper reading: 231 vs 212, p = 9·10⁻²⁸", lambda: means_p(MC, HS_PAPER, "TD(0.5)")),
    Quote(
        R,
        "hs is significantly slower than TD(0.5) with either trace kind and in either reading",
        lambda: [
            every(
                verdicts(
                    AC,
                    [
                        (HS_GRAD, "TD(0.5)"),
                        (HS_DUTCH, "TD(0.5) [dutch]"),
                        (HS_PAPER, "TD(0.5)"),
                        ("TD-conj hs [paper, dutch, ours]", "TD(0.5) [dutch]"),
                    ],
                ),
                "reversed",
            ).replace("reversed", "significantly slower")
        ],
    ),
    Quote(R, "Accumulating: 195 vs 175, p = 1·10⁻⁵", lambda: means_p(AC, HS_GRAD, "TD(0.5)")),
    Quote(R, "Dutch: 196 vs 176, p = 2·10⁻⁵", lambda: means_p(AC, HS_DUTCH, "TD(0.5) [dutch]")),
    Quote(R, "Paper reading: 192 vs 175, p = 3·10⁻⁷", lambda: means_p(AC, HS_PAPER, "TD(0.5)")),
    Quote(
        R,
        "hs [paper] is significantly slower than TD(0.5) with the same (accumulating) traces: "
        "682 ± 67.5 against 556 ± 53.4 steps, p = 0.004",
        lambda: [
            as_said(pair(HW, HS_PAPER, "TD(0.5)").verdict(), {"reversed": "significantly slower"}),
            *cis_p(HW, HS_PAPER, "TD(0.5)"),
        ],
    ),
    Quote(
        R,
        "After learning not significant from any start (p = 0.19–0.56)",
        hs_after_learning_against_its_control,
    ),
    Quote(
        R,
        "**reversed**, the paper's reading is significantly slower than the gradient reading "
        "(231 vs 225, p = 1·10⁻⁵)",
        lambda: [pair(MC, HS_PAPER, HS_GRAD).verdict(), *means_p(MC, HS_PAPER, HS_GRAD)],
    ),
    Quote(
        R,
        "hs and fr **not significant** (hs: 192 vs 195, p = 0.53; fr: 190 vs 185, p = 0.20)",
        lambda: [
            every(
                verdicts(AC, [(HS_PAPER, HS_GRAD), ("TD-conj fr [paper]", FR_GRAD)]),
                "not significant",
            ),
            *means_p(AC, HS_PAPER, HS_GRAD),
            *means_p(AC, "TD-conj fr [paper]", FR_GRAD),
        ],
    ),
    Quote(
        R,
        "pr **holds**, the paper's reading is significantly faster (189 vs 198, p = 0.009)",
        lambda: [
            pair(AC, "TD-conj pr [paper]", "TD-conj pr [gradient]").verdict(),
            *means_p(AC, "TD-conj pr [paper]", "TD-conj pr [gradient]"),
        ],
    ),
    Quote(
        R,
        "(hs [paper] accumulating 682 ± 67.5 against hs [gradient, dutch, ours] 524 ± 56.1, "
        "p = 7·10⁻⁴)",
        lambda: cis_p(HW, HS_PAPER, HS_DUTCH),
    ),
    Quote(R, "CI over 30 runs)", lambda: [runs_per_learner(AC)]),
    Quote(
        R,
        "hs [paper] 59.9 % ± 0.3, hs [gradient] 65.0 % ± 0.3 (accumulating; dutch 59.6 % and "
        "65.0 %); fr 76–77 %, pr 79–81 %",
        lambda: [
            *oob(AC, HS_PAPER),
            *oob(AC, HS_GRAD),
            oob(AC, "TD-conj hs [paper, dutch, ours]")[0],
            oob(AC, HS_DUTCH)[0],
            *oob_range(AC, "fr"),
            *oob_range(AC, "pr"),
        ],
    ),
    Quote(R, "CI over 10 runs)", lambda: [runs_per_learner(HW)]),
    Quote(
        R,
        "hs [paper] 14.2 % ± 1.1, hs [gradient, dutch] 31.7 % ± 0.8, fr 78.1 % ± 0.5, pr [paper, "
        "dutch] 85.9 % ± 0.3",
        lambda: [
            *oob(HW, HS_PAPER),
            *oob(HW, HS_DUTCH),
            *oob(HW, FR_GRAD),
            *oob(HW, "TD-conj pr [paper, dutch, ours]"),
        ],
    ),
    Quote(
        R,
        "TD(0.9) is the best λ by mean with either trace kind",
        lambda: [every([best_fixed(MC, t) for t in ("accumulating", "dutch")], "TD(0.9)")],
    ),
    Quote(
        R,
        "Against every λ ≤ 0.5, and λ = 0.95 with dutch traces: **holds**",
        lambda: [
            every(
                td9_against(["0", "0.4", "0.5"], "accumulating")
                + td9_against(["0", "0.4", "0.5", "0.95"], "dutch"),
                "holds",
            )
        ],
    ),
    Quote(
        R,
        "Against λ = 0.95 with accumulating traces: **Welch only** (p = 0.048, Mann–Whitney "
        "p = 0.062)",
        lambda: [
            pair(MC, "TD(0.9)", "TD(0.95)").verdict(),
            pair(MC, "TD(0.9)", "TD(0.95)").welch,
            pair(MC, "TD(0.9)", "TD(0.95)").mann_whitney,
        ],
    ),
    Quote(
        R,
        "Against λ = 0.8: **not significant**",
        lambda: [
            every(
                td9_against(["0.8"], "accumulating") + td9_against(["0.8"], "dutch"),
                "not significant",
            )
        ],
    ),
    Quote(
        R,
        "Dutch: TD(0.9) 177 ± 5.0, TD(0.8) 182 ± 2.6 (p = 0.08), TD(0.95) 186 ± 6.3 (p = 0.04), "
        "TD(0.5) 203 ± 1.5 (p = 1·10⁻¹¹)",
        lambda: [
            *ci(MC, "TD(0.9) [dutch]"),
            *[
                v
                for x in ("TD(0.8) [dutch]", "TD(0.95) [dutch]", "TD(0.5) [dutch]")
                for v in (*ci(MC, x), pair(MC, "TD(0.9) [dutch]", x).welch)
            ],
        ],
    ),
    Quote(
        R,
        "Accumulating: 201 against 203 (p = 0.30) and 211 (p = 0.048)",
        lambda: [
            *means_p(MC, "TD(0.9)", "TD(0.8)"),
            mean(MC, "TD(0.95)"),
            pair(MC, "TD(0.9)", "TD(0.95)").welch,
        ],
    ),
    Quote(
        R,
        "accumulating traces: **reversed**, TD(0.5) is best and beats TD(0.9)",
        lambda: [pair(AC, "TD(0.9)", "TD(0.5)").verdict(), best_fixed(AC, "accumulating")],
    ),
    Quote(
        R,
        "Dutch traces: TD(0.9) is best by mean; against λ = 0.95 **holds**, against λ = 0.8 and "
        "0.5 **not significant**",
        lambda: [
            best_fixed(AC, "dutch"),
            pair(AC, "TD(0.9) [dutch]", "TD(0.95) [dutch]").verdict(),
            every(
                verdicts(
                    AC,
                    [
                        ("TD(0.9) [dutch]", "TD(0.8) [dutch]"),
                        ("TD(0.9) [dutch]", "TD(0.5) [dutch]"),
                    ],
                ),
                "not significant",
            ),
        ],
    ),
    Quote(
        R,
        "Accumulating: TD(0.5) 175 ± 4.0, TD(0.9) 187 ± 8.3 (p = 0.009), TD(0.8) 187 ± 8.3, "
        "TD(0.95) 218 ± 10.9",
        lambda: [
            *ci(AC, "TD(0.5)"),
            *ci(AC, "TD(0.9)"),
            pair(AC, "TD(0.9)", "TD(0.5)").welch,
            *ci(AC, "TD(0.8)"),
            *ci(AC, "TD(0.95)"),
        ],
    ),
    Quote(
        R,
        "Dutch: TD(0.9) 172 ± 5.7, TD(0.8) 173 ± 6.7 (p = 0.87), TD(0.5) 176 ± 4.8 (p = 0.35), "
        "TD(0.95) 197 ± 9.3 (p = 2·10⁻⁵)",
        lambda: [
            *ci(AC, "TD(0.9) [dutch]"),
            *[
                v
                for x in ("TD(0.8) [dutch]", "TD(0.5) [dutch]", "TD(0.95) [dutch]")
                for v in (*ci(AC, x), pair(AC, "TD(0.9) [dutch]", x).welch)
            ],
        ],
    ),
    Quote(
        R,
        "**not significant**: the best λ by mean is 0.95, and 0.8, 0.9 and 0.95 do not differ "
        "significantly",
        homing_lams_like_the_best,
    ),
    Quote(
        R,
        "TD(0.95) 416 ± 44.1, TD(0.9) 461 ± 60.2, TD(0.8) 469 ± 63.4; 0.9 vs 0.8 p = 0.82, 0.9 vs "
        "0.95 p = 0.20",
        lambda: [
            *ci(HW, "TD(0.95) [dutch]"),
            *ci(HW, "TD(0.9) [dutch]"),
            *ci(HW, "TD(0.8) [dutch]"),
            pair(HW, "TD(0.9) [dutch]", "TD(0.8) [dutch]").welch,
            pair(HW, "TD(0.9) [dutch]", "TD(0.95) [dutch]").welch,
        ],
    ),
    Quote(
        R,
        "TD(0.95) beats TD(0.4) (525 ± 32.1), p = 3·10⁻⁴",
        lambda: [
            as_said(pair(HW, "TD(0.95) [dutch]", "TD(0.4) [dutch]").verdict(), {"holds": "beats"}),
            *ci(HW, "TD(0.4) [dutch]"),
            pair(HW, "TD(0.95) [dutch]", "TD(0.4) [dutch]").welch,
        ],
    ),
    Quote(
        R,
        "no λ above 0.95 ran",
        lambda: [max(lam(x) for x in ev.final_labels(HW) if x.startswith("TD("))],
    ),
    Quote(
        R,
        "against the best TD(λ): **holds**. Against TD(0): **reversed** (hs moves θ 3× more)",
        dtheta_claims,
    ),
    Quote(
        R,
        "hs [paper] 2,850 ± 629, TD(0.95) 11,500 ± 2,040 (p = 2·10⁻⁶), TD(0) 951 ± 56 "
        "(p = 7·10⁻⁵); hs [gradient, dutch] 23,200 ± 22,400",
        lambda: [
            *ci(HW, HS_PAPER, "sum_abs_dtheta"),
            *ci(HW, "TD(0.95) [dutch]", "sum_abs_dtheta"),
            pair(HW, HS_PAPER, "TD(0.95) [dutch]", "sum_abs_dtheta").welch,
            *ci(HW, "TD(0) [dutch]", "sum_abs_dtheta"),
            pair(HW, HS_PAPER, "TD(0) [dutch]", "sum_abs_dtheta").welch,
            *ci(HW, HS_DUTCH, "sum_abs_dtheta"),
        ],
    ),
    # results.md: the method
    Quote(R, "TD(λ) for λ = 0, 0.4, 0.5, 0.8, 0.9 and 0.95", study_lams),
    Quote(R, "24 jobs", lambda: [study_jobs()]),
    Quote(
        R,
        "seed=1000 (never a study seed)",
        lambda: [the((float(r["seed"]) for d in (MC, AC, HW) for r in ev.final_rows(d)), "seed")],
    ),
    Quote(R, "11 α₀ (0.0125 … 0.4, ×√2) × 20 seeds | 24 × 30 runs", lambda: study_grid(MC)),
    Quote(R, "9 α₀ (0.00884 … 0.141, ×√2) × 20 seeds | 24 × 30 runs", lambda: study_grid(AC)),
    Quote(
        R,
        "per run and start, 10 ε-greedy",
        lambda: [
            the(
                (
                    v
                    for x in ev.final_labels(HW)
                    for s in checked.STARTS.values()
                    for v in ev.final_runs(HW, x, f"eval_{s}_episodes")
                ),
                "evaluation episodes",
            )
        ],
    ),
    Quote(R, "a reduced study (5 α₀ × 4 seeds)", lambda: homing_study("homing_study_reduced")),
    Quote(R, "a 150-episode study (4 runs per α₀)", lambda: homing_study("homing_study")[1:]),
    Quote(R, "10 pairs × 10 runs", lambda: [len(ev.final_labels(HW)), runs_per_learner(HW)]),
    Quote(
        R,
        "The homing pairs: TD(λ) for λ = 0, 0.4, 0.8, 0.9, 0.95 [dutch]",
        lambda: sorted(lam(x) for x in fixed_labels(HW, "dutch")),
    ),
    # results.md: the limits
    Quote(
        R,
        "Its study picked the same α₀, and 377 of its 720 final runs are bit-identical",
        recipe_bits,
    ),
    Quote(
        R,
        "+3.1 steps (p = 0.15, not significant) on one machine, +4.8 (p = 0.03, reversed) on the "
        "other",
        accumulating_only_rows,
    ),
    Quote(
        R,
        "In 8 of fr's 10 runs the largest |θ| at the end is 10⁶–10¹³ (every other learner's: "
        "73–8,000), though its Σ|Δθ| over the last 50 episodes is 24–63× below its peak",
        fr_extents,
    ),
    Quote(R, "runs 3 and 6 diverged", fr_diverged_runs),
    Quote(R, "fr's α₀ = 0.02 is at the edge (0.04 diverged in the study)", fr_alphas),
    Quote(
        R,
        "Its two runs with the smallest θ took 520 and 497 steps per episode, within its others' "
        "403–532",
        fr_smallest_theta,
    ),
    Quote(
        R,
        "every algorithm × trace at 413–462 steps, eight best α₀ on the grid's edge); the "
        "150-episode one has 4 runs per α₀",
        reduced_study_flat,
    ),
    # benchmark.md: the answer
    Quote(
        B,
        "Classical snapshot homing reaches 38 %",
        lambda: [100 * pooled("run_and_tumble", "return_ratio")[0]],
    ),
    Quote(
        B,
        "85 % of the starts over 6 agents, at median route efficiency 0.43, against 43 % for the "
        "best TD(λ)",
        lambda: [
            100 * pooled(HS_DUTCH, "return_ratio")[0],
            len(checked.learner_runs(HS_DUTCH)),
            pooled(HS_DUTCH, "median_efficiency")[0],
            100 * pooled("TD(0.95) [dutch]", "return_ratio")[0],
        ],
    ),
    Quote(
        B,
        "one of two made against TD(0.95) on the grid: Holm-corrected Welch p = 0.0066, "
        "Mann–Whitney p = 0.010, holds",
        further_return_ratio,
    ),
    Quote(
        B,
        "would meet the goals (1.00 and 0.87)",
        lambda: [pooled("imitate_actions_s1", k)[0] for k in ("return_ratio", "median_efficiency")],
    ),
    Quote(
        B,
        "would not (0.88 and 0.55)",
        lambda: [pooled("imitate_values_s1", k)[0] for k in ("return_ratio", "median_efficiency")],
    ),
    Quote(B, "the largest: 0.66 against 0.52, not significant after Holm", largest_lever),
    Quote(
        B,
        "One grid of 100 starts (every 15 cm × 4 headings over the free floor, 400 steps per "
        "start)",
        the_grid,
    ),
    # benchmark.md: the final's learners on the grid
    Quote(B, "Means over 4 and 6 runs", lambda: learner_runs_count(FR_GRAD, "TD(0.95) [dutch]")),
    Quote(B, "Means over 6 and 6 runs", lambda: learner_runs_count(HS_DUTCH, "TD(0.95) [dutch]")),
    Quote(
        B,
        "differ from TD(0.95) in no measure significantly",
        lambda: [
            every(
                [grid_versus(a, m.key).verdict() for a in (FR_GRAD, HS_PAPER) for m in ev.MEASURES],
                "not significant",
            ).replace("not significant", "in no measure significantly")
        ],
    ),
    Quote(
        B,
        "homes from more of the room (**holds**; Holm-corrected over this page's two further "
        "pairs, Welch p = 0.0066)",
        lambda: [grid_versus(HS_DUTCH, "return_ratio").verdict(), *further_return_ratio()[:2]],
    ),
    Quote(
        B,
        "by more efficient routes (**holds**) and more often within 1.25 × the shortest route "
        "(**holds**)",
        lambda: [grid_versus(HS_DUTCH, k).verdict() for k in ("median_efficiency", "within_125")],
    ),
    Quote(
        B,
        "Its first moves are better aimed by Welch's test only",
        lambda: [
            as_said(
                grid_versus(HS_DUTCH, "angular_error_deg").verdict(),
                {"Welch only": "Welch's test only"},
            )
        ],
    ),
    # benchmark.md: what the features allow
    Quote(
        B,
        "return ratio 0.95 [0.89, 0.98] and median efficiency 0.58 [0.42, 0.68]",
        lambda: [
            *pooled("imitate_values_s1_gamma0.98", "return_ratio"),
            *pooled("imitate_values_s1_gamma0.98", "median_efficiency"),
        ],
    ),
    Quote(
        B,
        "gives 0.83 [0.74, 0.89] and 0.47 [0.37, 0.63]",
        lambda: [
            *pooled(r"imitate_values_s1_gamma0\.9", "return_ratio"),
            *pooled(r"imitate_values_s1_gamma0\.9", "median_efficiency"),
        ],
    ),
    # benchmark.md: the levers
    Quote(B, "Holm over the seven arms", lambda: [len(checked.lever_arms()) - 1]),
    Quote(B, "4 independent runs per job", lambda: [runs_per_job()]),
    Quote(
        B,
        "(0.34, 0.19 against 0.52; Holm-corrected p 0.16 / 0.31 and 0.09 / 0.057)",
        fewer_starts,
    ),
    Quote(
        B,
        "Runs: starts_train 8, starts_random 4, starts_mix 4, starts_curriculum 4, hs_dutch 4, "
        "action_gap_0.5 4, strips4 8, episodes300 8",
        lambda: [len(rows) for rows in checked.lever_arms().values()],
    ),
    Quote(B, "7 arms against starts_train per measure", lambda: [len(checked.lever_arms()) - 1]),
    Quote(B, "Seeds 2000 and 2001", lever_seeds),
    Quote(B, "2–3 training-start episodes per run", goal_episodes),
    # benchmark.md: a neural Q and a flat α (their own baseline, levers_q_*.csv)
    Quote(
        B,
        "Runs: starts_train 4, mlp_obgd 4, mlp_obgd_g0.98 4, alpha_flat 4",
        lambda: [len(rows) for rows in checked.lever_arms("levers_q").values()],
    ),
    Quote(
        B,
        "3 arms against starts_train per measure",
        lambda: [len(checked.lever_arms("levers_q")) - 1],
    ),
    Quote(B, "**Limits**: 4 runs per arm", lambda: [runs_per_job("levers_q")]),
    Quote(B, "Seed\n2000, commit 35c9166", lambda: lever_seeds("levers_q")),
    Quote(B, "spread widely (0.05–0.76)", q_baseline_spread),
]


# -- the allowlist: numbers that are no data, and those no committed row backs --------------------

SETTING, CONSTANT, PAPER = "setting", "design constant", "the paper's"
UNVERIFIED = "UNVERIFIED: no committed row"
CATEGORIES = (SETTING, CONSTANT, PAPER, "citation", "version", "issue", UNVERIFIED)
ALLOWLIST = [
    # README.md
    Allowed(README, "Altahhan 2011", "citation: the paper's year"),
    Allowed(README, "Python ≥ 3.10", "version: the Python the package needs"),
    Allowed(README, "torch 2.13", "version: the torch the script installs"),
    Allowed(README, "2 agents × 150 episodes", f"{SETTING}: the default training"),
    Allowed(README, "100-start catchment grid", f"{SETTING}: the published grid"),
    Allowed(README, "(2011)", "citation: the paper's year"),
    Allowed(README, "pp. 225–254. doi:10.5772/13817", "citation: the paper's pages and DOI"),
    # results.md
    Allowed(R, "95 % CI", f"{SETTING}: the intervals' confidence"),
    Allowed(R, "95 % Student-t CI", f"{SETTING}: the intervals' confidence"),
    Allowed(R, "Wilson 95 % interval", f"{SETTING}: the intervals' confidence"),
    Allowed(R, "within 185 steps", f"{CONSTANT}: the paper's bound on a good route"),
    Allowed(R, "[0, 1]", f"{CONSTANT}: λ's range"),
    Allowed(R, "0.0058 %", f"{PAPER} figure (Fig. 6), quoted"),
    Allowed(R, "ψ 0.96/0.94", f"{SETTING}: the homing thresholds"),
    Allowed(R, "near λ = 0.9", f"{PAPER} claim: the λ it names"),
    Allowed(R, "λ ≤ 0.5", f"{CONSTANT}: λs of the TD(λ) grid, naming learners"),
    Allowed(R, "λ = 0.95", f"{CONSTANT}: a λ of the TD(λ) grid, naming a learner"),
    Allowed(R, "λ = 0.8", f"{CONSTANT}: a λ of the TD(λ) grid, naming a learner"),
    Allowed(R, "and 0.5 **not", f"{CONSTANT}: a λ of the TD(λ) grid, naming a learner"),
    Allowed(R, "0.9 vs 0.8", f"{CONSTANT}: λs of the TD(λ) grid, naming learners"),
    Allowed(R, "0.9 vs 0.95", f"{CONSTANT}: λs of the TD(λ) grid, naming learners"),
    Allowed(R, "episodes 1–500", f"{SETTING}: the homing final's episodes"),
    Allowed(R, "seed=0", f"{SETTING}: the study seed"),
    Allowed(R, "p < 0.05", f"{CONSTANT}: SPEC §6's level"),
    Allowed(R, "p ≥ 0.05", f"{CONSTANT}: SPEC §6's level"),
    Allowed(
        R,
        "50 episodes, cap 1000, tile coding 8 tilings of 8×8, ε = 0, Q₀ = 0, γ = 1",
        f"{SETTING}: MountainCar's configuration",
    ),
    Allowed(R, "50 episodes, cap 500, 16 tilings", f"{SETTING}: Acrobot's configuration"),
    Allowed(R, "×√2", f"{CONSTANT}: the α₀ grid's ratio"),
    Allowed(R, "ε₀ = 0.05", f"{SETTING}: the homing world's exploration"),
    Allowed(R, "500 episodes, cap 1000", f"{SETTING}: the homing final's configuration"),
    Allowed(R, "(ε = 0.0167)", f"{SETTING}: the evaluation's ε"),
    Allowed(R, "150-episode", f"{SETTING}: the homing study's episodes"),
    Allowed(R, "past 10¹²", f"{CONSTANT}: the study's divergence rule"),
    Allowed(R, "over the last 50 episodes", f"{SETTING}: the column's window"),
    # benchmark.md
    Allowed(B, "trained 500 episodes", f"{SETTING}: the learners' training"),
    Allowed(B, "(4 strips, the", f"{SETTING}: the lever's features"),
    Allowed(
        B,
        "The goals: return ratio ≥ 0.95, median route efficiency ≥ 0.8, first-move angular error "
        "≤ 12°, ≥ 90 % of training-start episodes home within 185 steps",
        f"{CONSTANT}: the benchmark's goals",
    ),
    Allowed(B, "ψ 0.96 / 0.94", f"{SETTING}: the homing thresholds"),
    Allowed(B, "σ̂² = 0.0045", f"{SETTING}: the ground truth's σ̂²"),
    Allowed(B, "95 % intervals", f"{SETTING}: the intervals' confidence"),
    Allowed(B, "2 runs × 150 episodes", f"{SETTING}: the flagship's training"),
    Allowed(B, '"run 1"', f"{SETTING}: a run's index"),
    Allowed(B, "within 185 steps", f"{CONSTANT}: the paper's bound on a good route"),
    Allowed(B, "one run per seed from 1000 up", f"{SETTING}: the learners' seeds"),
    Allowed(B, "within 1.25 × the shortest route", f"{CONSTANT}: the measure's bound"),
    Allowed(B, "(ε = 0.05)", f"{SETTING}: the probe's exploration"),
    Allowed(B, "stays far from 0.8", f"{CONSTANT}: the goal's efficiency"),
    Allowed(B, "γ = 0.98", f"{SETTING}: the probe's discount"),
    Allowed(B, "γ = 0.9", f"{SETTING}: the probe's discount"),
    Allowed(B, "(0.3.0)", "version: the release the levers ran at"),
    Allowed(B, "within 30 route steps of home, 10 more per homing", f"{SETTING}: the curriculum"),
    Allowed(
        B, "(−1/(1 − γ) at\nγ = 0.98; lower still at γ = 1)", f"{CONSTANT}: the floor of γ's values"
    ),
    Allowed(
        B,
        "(an MLP 774–32–32–3\nper run, sparse init and layer norm, γ = 1)",
        f"{SETTING}: the arm's network",
    ),
    Allowed(B, "one α₀ per arm, 150 episodes", f"{SETTING}: the arms' training"),
    Allowed(B, "5 mm × 84-heading lattice", f"{SETTING}: the route planner's lattice"),
    Allowed(B, "(1 cm margin)", f"{SETTING}: the IR layer's margin"),
    Allowed(B, "robot radius + 3 cm", f"{SETTING}: the starts' clearance"),
    Allowed(B, "min(1, shortest / steps) (0 if not home)", f"{CONSTANT}: the definition"),
    Allowed(B, "first 13 steps'", f"{SETTING}: the first move's length"),
    Allowed(B, "Chahl 2003", "citation: the method's year"),
    Allowed(B, "turn 3–21 steps", f"{SETTING}: the classical method's turns"),
]


# -- the checks ------------------------------------------------------------------------------------


def prose(text: str, name: str) -> list[pg.Block]:
    """A page's blocks but the rows of the tables test_results_drift.py checks."""
    left_to_tables = {(h, first) for p, h, first in checked.CHECKED_TABLES if p == name}
    return [b for b in pg.blocks(text) if b.table not in left_to_tables]


def inside(spans: list[tuple[int, int]], start: int, end: int) -> bool:
    return any(a <= start and end <= b for a, b in spans)


def excused(name: str, text: str) -> list[tuple[int, int]]:
    """Where the allowlisted texts of page ``name`` stand in a block's text."""
    return [s for a in ALLOWLIST if a.page == name for s in pg.spans(text, a.text)]


def quoted(text: str, start: int, end: int, skip: list[tuple[int, int]]) -> list[str]:
    """The numbers of ``text[start:end]``, in order, and its spelled-out counts ("twelve"), but
    those inside ``skip`` (allowlisted texts: a setting within a sentence)."""
    found = [(s, t) for s, e, t in pg.prose_numbers(text) if start <= s and e <= end]
    words = re.finditer(rf"\b({'|'.join(WORDS)})\b", text[start:end], flags=re.I)
    found += [(start + m.start(), str(WORDS[m.group().lower()])) for m in words]
    return [t for s, t in sorted(found) if not inside(skip, s, s + len(t))]


@functools.cache
def data(q: Quote) -> list:
    """A quote's numbers and words from the data (once per session)."""
    return q.data()


def registry_problems(texts: dict[str, str], registry: list[Quote] = REGISTRY) -> list[str]:
    """Each quote must stand on its page and its numbers and words must be the data's."""
    out, blocks = [], {name: prose(text, name) for name, text in texts.items()}
    for q in registry:
        want = data(q)
        numbers = [float(v) for v in want if not isinstance(v, str)]
        words = [v for v in want if isinstance(v, str)]
        hits = [(b, s) for b in blocks[q.page] for s in pg.spans(b.text, q.text)]
        if not hits:
            out.append(f'{q.page}: no longer says "{q.text}"; the data give {show(want)}')
        for b, (start, end) in hits:
            shown = quoted(b.text, start, end, excused(q.page, b.text))
            ok = len(shown) == len(numbers) and all(map(pg.agrees, map(pg.number, shown), numbers))
            if not ok or any(w not in q.text for w in words):
                out.append(f'{q.page}:{b.line} "{q.text}": {differences(shown, want)}')
    return out


def differences(shown: list[str], want: list) -> str:
    """What the page says and what the data give: the numbers that differ, where the page has
    as many as the data, else all of them."""
    numbers = [v for v in want if not isinstance(v, str)]
    words = [v for v in want if isinstance(v, str)]
    if len(shown) == len(numbers):
        pairs = [
            (s, v) for s, v in zip(shown, numbers, strict=True) if not pg.agrees(pg.number(s), v)
        ]
        if pairs:
            return "; ".join(f"the page says {s}, the data give {v:.4g}" for s, v in pairs)
        return f"the data give {', '.join(repr(w) for w in words)}, which the page does not say"
    return f"the page says {', '.join(shown)}, the data give {show(want)}"


def show(values: list) -> str:
    return ", ".join(v if isinstance(v, str) else f"{float(v):.4g}" for v in values)


def unchecked_numbers(texts: dict[str, str]) -> list[str]:
    """Every number of the pages' prose that no quote recomputes and no allowlisted text
    excuses."""
    out = []
    for name, text in texts.items():
        quotes = [q.text for q in REGISTRY if q.page == name]
        for b in prose(text, name):
            covered = excused(name, b.text) + [s for q in quotes for s in pg.spans(b.text, q)]
            for start, end, number in pg.prose_numbers(b.text):
                if not inside(covered, start, end):
                    context = b.text[max(0, start - 40) : end + 40]
                    out.append(
                        f'{name}:{b.line}: {number} in "…{context}…" is neither recomputed '
                        "(REGISTRY) nor allowlisted (ALLOWLIST)"
                    )
    return out


def pages() -> dict[str, str]:
    return {name: (ev.ROOT / name).read_text() for name in PAGES}


def test_every_quoted_number_is_its_data():
    problems = registry_problems(pages())
    assert not problems, "\n".join(problems)


def test_every_number_in_prose_is_recomputed_or_allowlisted():
    problems = unchecked_numbers(pages())
    assert not problems, "\n".join(problems)


def test_the_allowlist_is_on_its_pages_and_says_why():
    texts = pages()
    for a in ALLOWLIST:
        text = " ".join(texts[a.page].split())
        assert " ".join(a.text.split()) in text, f"{a.page}: no longer says {a.text!r}: drop it"
        assert a.reason.startswith(CATEGORIES), f"{a.text!r}: a reason of no category: {a.reason}"
        assert pg.prose_numbers(a.text), f"{a.text!r}: allowlists no number"
        assert a.reason == UNVERIFIED or "UNVERIFIED" not in a.reason


# -- the checks fail where they must ---------------------------------------------------------------


def edited(name: str, old: str, new: str) -> dict[str, str]:
    """The pages, with ``old`` replaced by ``new`` once on page ``name`` (in memory)."""
    texts = pages()
    assert texts[name].count(old) == 1, f"{old!r} is not once on {name}"
    texts[name] = texts[name].replace(old, new)
    return texts


def test_a_changed_prose_number_fails():
    texts = edited(RESULTS, "mean λ_t 0.47", "mean λ_t 0.48")
    assert registry_problems(texts) == [
        f'{RESULTS}: no longer says "the paper\'s hs has mean λ_t 0.47"; the data give 0.4745'
    ]
    assert len(unchecked_numbers(texts)) == 1 and " 0.48 in " in unchecked_numbers(texts)[0]


def test_a_changed_number_in_a_long_quote_is_named():
    texts = edited(BENCHMARK, "Mann–Whitney p = 0.010, holds", "Mann–Whitney p = 0.020, holds")
    assert registry_problems(texts) == [
        f'{BENCHMARK}: no longer says "one of two made against TD(0.95) on the grid: '
        'Holm-corrected Welch p = 0.0066, Mann–Whitney p = 0.010, holds"; the data give 2, '
        "0.006634, 0.009996, holds"
    ]


def test_data_that_moved_are_named_with_the_page_number():
    """Where the evidence changes under a page (a rerun), the quote stands but its numbers and
    words are no longer the data's: the message names the number and the word."""
    moved = [
        Quote(RESULTS, "the paper's hs has mean λ_t 0.47", lambda: [0.52]),
        Quote(RESULTS, "Against λ = 0.8: **not significant**", lambda: ["holds"]),
    ]
    assert registry_problems(pages(), moved) == [
        f'{RESULTS}:35 "the paper\'s hs has mean λ_t 0.47": the page says 0.47, the data give 0.52',
        f"{RESULTS}:66 \"Against λ = 0.8: **not significant**\": the data give 'holds', which "
        "the page does not say",
    ]


def test_a_changed_verdict_in_prose_fails():
    texts = edited(RESULTS, "Against λ = 0.8: **not significant**", "Against λ = 0.8: **holds**")
    assert registry_problems(texts) == [
        f'{RESULTS}: no longer says "Against λ = 0.8: **not significant**"; the data give '
        "not significant"
    ]


def test_a_new_number_in_prose_must_be_verified_or_allowlisted():
    texts = edited(
        BENCHMARK, "none meets a goal.**", "none meets a goal.** The best arm homes 61 %."
    )
    problems = unchecked_numbers(texts)
    assert len(problems) == 1 and re.match(rf"{BENCHMARK}:\d+: 61 in ", problems[0])
