"""The final comparison's report (``homing-report`` of a ``+experiment=final`` sweep, SPEC §6).

Input: job folders of ``homing-train -m +experiment=final``, each one algorithm at the best α₀
its parameter study found (the choice in ``final_alpha.json``); the numbers come from
:mod:`.final_compare`. "Best" is chosen on these (fresh-seed) data by the mean of the first
measure; the α₀ were chosen on the study's seeds.

Outputs in the report folder: ``final.md``, ``final.csv`` (every algorithm's cells),
``final_answer.csv`` (the answer's rows) and ``final.png`` (performance over episodes 1..N).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from torch_homing.config import StudyConfig
from torch_homing.trainers import plots, stats
from torch_homing.trainers.labels import reading_name, study_label
from torch_homing.trainers.report.final_compare import (  # noqa: F401 (is_final, per_run, STEPS: re-exported)
    AFTER,
    STEPS,
    SUCCESS,
    Quantity,
    answer,
    asked,
    choice,
    curve_quantities,
    episodes_n,
    finished,
    is_final,
    is_homing,
    paper_hs,
    per_run,
    summary_rows,
)
from torch_homing.trainers.report.jobs import (
    Job,
    ReportError,
    commits_text,
    job_folders,
    load_jobs,
    sweep_command,
)
from torch_homing.trainers.report.measures import STARTS, has_start

plt = plots.plt


# -- the figure ------------------------------------------------------------------------------------


def _base(job: Job) -> str:
    """One colour per form and λ, the same for both readings (the paper's reading is dashed)."""
    return study_label(job.cfg.algo).removesuffix(" [paper]").removesuffix(" [gradient]")


def episode_curve(job: Job, quantity: Quantity, n: int, confidence: float) -> np.ndarray:
    """``[3, n]``: per episode 1..n, the mean over runs and its Student-t interval."""
    data = plots.by_episode(job.rows, quantity.key, job.runs)[:, :n]
    cis = [stats.mean_ci(data[:, e], confidence) for e in range(data.shape[1])]
    return np.array([[c.mean, c.low, c.high] for c in cis]).T


def draw(rows: list[dict[str, Any]], n: int, confidence: float) -> Any:
    jobs = [r["job"] for r in rows]
    homing = any(is_homing(j) for j in jobs)
    quantities = curve_quantities(homing)
    traces = list(dict.fromkeys(j.trace for j in jobs))
    bases = list(dict.fromkeys(_base(j) for j in jobs))
    cmap = plt.get_cmap("tab10" if len(bases) <= 10 else "tab20")
    window = max(1, n // 50)  # long runs: a running mean, or 500 noisy points hide the curves
    height = max(3.8, 0.17 * len(rows) + 1.2) * len(quantities)  # room for every label
    fig, axes = plt.subplots(
        len(quantities), len(traces) + 1, squeeze=False, figsize=(5 * len(traces) + 6, height)
    )
    for i, q in enumerate(quantities):
        for k, trace in enumerate(traces):
            ax = axes[i, k]
            for job in (j for j in jobs if j.trace == trace):
                curve = episode_curve(job, q, n, confidence)
                mean, low, high = (plots.smooth(c, window) for c in curve)
                x = np.arange(1, len(mean) + 1)
                colour = cmap(bases.index(_base(job)) % cmap.N)
                ls = "--" if reading_name(job.cfg.algo) == "paper" and not job.is_lambda else "-"
                ax.plot(x, mean, ls, lw=1.2, color=colour, label=study_label(job.cfg.algo))
                finite = np.isfinite(low) & np.isfinite(high)
                ax.fill_between(x[finite], low[finite], high[finite], color=colour, alpha=0.12)
            ax.set_title(f"{trace} traces" if i == 0 else "")
            ax.set_xlabel("episode")
            ax.set_ylabel(q.title + (f" (running mean of {window})" if window > 1 else ""))
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.legend(fontsize=6)
        ax = axes[i, -1]  # every algorithm's mean over episodes 1..n, best at the top
        mine = sorted(
            rows,
            key=lambda r: r[q.key].mean if math.isfinite(r[q.key].mean) else math.inf,
            reverse=not q.higher,
        )
        for y, r in enumerate(mine):
            ci, colour = r[q.key], cmap(bases.index(_base(r["job"])) % cmap.N)
            if math.isfinite(ci.mean):
                err = [[ci.mean - ci.low], [ci.high - ci.mean]] if math.isfinite(ci.low) else None
                ax.errorbar([ci.mean], [y], xerr=err, fmt="o", color=colour, capsize=3, ms=4)
        ax.set_yticks(
            range(len(mine)), [f"{r['algorithm']}  α₀={r['alpha0']:g}" for r in mine], fontsize=6
        )
        ax.set_xlabel(f"{q.title}, mean over episodes 1–{n}")
        ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle(
        f"Final comparison: each algorithm at its own best α₀, mean over runs ± "
        f"{100 * confidence:g} % Student-t CI (dashed: the paper's reading)"
    )
    fig.tight_layout()
    return fig


# -- the text --------------------------------------------------------------------------------------


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _p(p: float) -> str:
    return "–" if not math.isfinite(p) else (f"{p:.3f}" if p >= 0.001 else f"{p:.1e}")


def _g(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "–"


def study_seeds(jobs: list[Job]) -> tuple[str, set[int]]:
    """The study's seeds line from its ``study_best.md`` (beside the CSV), and its seeds."""
    for job in jobs:
        src = choice(job).get("study_best")
        md = Path(src).with_name("study_best.md") if src else None
        if md is not None and md.is_file():
            for line in md.read_text().splitlines():
                if line.startswith("- seeds:"):
                    return line.removeprefix("- seeds:").strip(), {
                        int(s) for s in re.findall(r"seed=(\d+)", line)
                    }
    return "not recorded beside the study's table", set()


def provenance(jobs: list[Job]) -> list[str]:
    """The command, the commits, the seeds, and where the α₀ came from."""
    command = sweep_command(jobs)
    seeds = sorted({(int(j.cfg.seed), j.runs) for j in jobs})
    sources = sorted({str(choice(j).get("study_best", j.cfg.final.get("best"))) for j in jobs})
    study_line, study = study_seeds(jobs)
    lines = [
        f"- command: `{command}`",
        f"- jobs: {job_folders(jobs)}",
        f"- commit: {commits_text(jobs)}",
        "- seeds: "
        + "; ".join(f"seed={s} (env seeds {s * 10_007}..{s * 10_007 + r - 1})" for s, r in seeds),
        f"- α₀ of each algorithm: its best on the study seeds ({study_line}), from "
        + ", ".join(f"`{s}`" for s in sources),
    ]
    reused = {s for s, _ in seeds} & study
    if reused:
        lines.append(f"- **the final reuses the study's seed {sorted(reused)}: not fresh seeds**")
    return lines


def _ci(ci: stats.MeanCI) -> str:
    return ci.format() if isinstance(ci, stats.MeanCI) else "–"


def past_divergence_bound(job: Job) -> list[int]:
    """The runs whose max|θ| at the end passed ``study.divergence_bound``: a study would have
    stopped them as diverged, a final lets them run (its results.json records the extent)."""
    extent = job.results.get("theta_extent")
    default = StudyConfig.divergence_bound
    bound = OmegaConf.select(job.cfg, "study.divergence_bound", default=default)
    return [] if extent is None else [r for r, x in enumerate(extent) if not x <= bound]


def summary_lines(rows: list[dict[str, Any]], n: int, c: str) -> list[str]:
    jobs = [r["job"] for r in rows]
    homing = any(is_homing(j) for j in jobs)
    quantities = (*curve_quantities(homing), SUCCESS)
    starts = [s for s in STARTS if has_start(jobs, s)]
    k = jobs[0].success_steps[-1]
    head = [
        "algorithm",
        "α₀",
        "runs",
        *(f"{q.arrow} {q.title}, 1–{n} ± {c} CI" for q in quantities),
        *(f"↑ after: home ≤ {k} steps, {STARTS[s]}" for s in starts),
        "note",
    ]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in rows:
        note = []
        if r["edge"]:
            note.append(f"**α₀ at the {r['edge']}**")
        if r["status"] != "finished":
            note.append(f"**{r['status']}**")
        if past := past_divergence_bound(r["job"]):
            note.append(f"**max\\|θ\\| passed the study's divergence bound in runs {past}**")
        cells = [
            _md(r["algorithm"]),
            f"{r['alpha0']:g}",
            str(r["runs"]),
            *(_ci(r[q.key]) for q in quantities),
            *(_ci(r[AFTER[s].column]) for s in starts),
            "; ".join(note),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def answer_lines(rows: list[dict[str, Any]], c: str) -> list[str]:
    head = [
        "comparison (A vs B)",
        "measure",
        f"A ± {c} CI",
        f"B ± {c} CI",
        "A − B",
        "Welch p",
        "Mann–Whitney p",
        'verdict on "A is better"',
    ]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    shown = set()
    for r in rows:
        a, b = r["a"], r["b"]
        what = (
            f"{r['comparison']}: **{_md(a.label) if a else '–'}** vs "
            f"**{_md(b.label) if b else '–'}**"
        )
        if r["comparison"] in shown:  # its further measures: the comparison is named once
            what = ""
        shown.add(r["comparison"])
        t = r["test"]
        if t is None:
            lines.append(f"| {what} | {r['why']} | | | | | | not tested |")
            continue
        lines.append(
            f"| {what} | {t['arrow']} {_md(t['measure'])} | {t['a'].format()} | "
            f"{t['b'].format()} | {_g(t['difference'])} | {_p(t['welch'].p_value)} | "
            f"{_p(t['mwu'].p_value)} | {t['verdict']} |"
        )
    return lines


def write_csvs(
    rows: list[dict[str, Any]],
    answers: list[dict[str, Any]],
    out: Path,
    asked: list[dict[str, Any]] | None = None,
) -> None:
    keys = [k for k, v in rows[0].items() if isinstance(v, stats.MeanCI)]
    with open(out / "final.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "algorithm",
                "trace",
                "folder",
                "status",
                "seed",
                "commit",
                "alpha0",
                "edge",
                "runs",
                *[f"{k}_{s}" for k in keys for s in ("mean", "low", "high", "n")],
            ]
        )
        for r in rows:
            job = r["job"]
            w.writerow(
                [
                    r["algorithm"],
                    r["trace"],
                    r["folder"],
                    r["status"],
                    int(job.cfg.seed),
                    job.results.get("commit", "not recorded"),
                    r["alpha0"],
                    r["edge"],
                    r["runs"],
                    *[x for k in keys for x in (r[k].mean, r[k].low, r[k].high, r[k].n)],
                ]
            )
    write_answer_csv(answers, out / "final_answer.csv")
    if asked:
        write_answer_csv(asked, out / "final_versus.csv")
    else:  # (not one of an earlier report's)
        (out / "final_versus.csv").unlink(missing_ok=True)


def write_answer_csv(answers: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "comparison",
                "a",
                "b",
                "measure",
                "a_mean",
                "a_low",
                "a_high",
                "a_n",
                "b_mean",
                "b_low",
                "b_high",
                "b_n",
                "difference",
                "welch_t",
                "welch_p",
                "mann_whitney_u",
                "mann_whitney_p",
                "verdict",
                "seeds",
                "commits",
            ]
        )
        for r in answers:
            t, both = r["test"], [j for j in (r["a"], r["b"]) if j is not None]
            names = [r["a"].label if r["a"] else "", r["b"].label if r["b"] else ""]
            commits = {str(j.results.get("commit", "?")) for j in both}
            made = [" ".join(sorted({str(j.cfg.seed) for j in both})), " ".join(sorted(commits))]
            if t is None:
                w.writerow([r["comparison"], *names, *[""] * 14, "not tested", *made])
                continue
            w.writerow(
                [
                    r["comparison"],
                    *names,
                    t["measure"],
                    t["a"].mean,
                    t["a"].low,
                    t["a"].high,
                    t["a"].n,
                    t["b"].mean,
                    t["b"].low,
                    t["b"].high,
                    t["b"].n,
                    t["difference"],
                    t["welch"].statistic,
                    t["welch"].p_value,
                    t["mwu"].statistic,
                    t["mwu"].p_value,
                    t["verdict"],
                    *made,
                ]
            )


#: under the answer table: how "best" was chosen and what the verdicts mean
ANSWER_NOTE = (
    "The α₀ of every algorithm was chosen on the study seeds; this comparison runs on fresh "
    'seeds (above). "Best" is chosen on these final data, by the mean of the first measure '
    "({first}) over runs, among the finished jobs: the best TD-conj over its forms, readings "
    "and trace kinds, the best TD(λ) over λ and trace kinds. The paper-faithful hs is TD-conj "
    "hs with accumulating traces and `reading=paper`; its control is TD(0.5) with the same "
    "traces. Two-sided Welch t-test and Mann–Whitney U over runs (the run is the unit; after "
    "learning, each run's share of its evaluation episodes, θ its own). Verdict (SPEC §6, from "
    "Welch's p): **holds** only at p < 0.05, **reversed** where A is significantly worse, "
    "**not significant** otherwise — with few runs a p above 0.05 is no evidence of equality."
)


def markdown(
    rows,
    answers,
    jobs,
    n,
    confidence,
    figure: str,
    paper: str | None = None,
    asked: list[dict[str, Any]] | None = None,
    paper_error: str | None = None,
) -> str:
    c = f"{100 * confidence:g} %"
    first = curve_quantities(any(is_homing(j) for j in jobs))[0]
    lines = [
        "# The final comparison: each algorithm at its own best α₀, on fresh seeds",
        "",
        *provenance(jobs),
        "",
    ]
    edges = [r for r in rows if r["edge"]]
    if edges:
        lines += [
            "**Warning:** the best α₀ of "
            + ", ".join(f"{r['algorithm']} ({r['alpha0']:g}, the {r['edge']})" for r in edges)
            + " lies at the edge of its study grid: its optimum was not bracketed, so it may "
            "run here at a step size that is not its best (extend its grid and rerun the "
            "study).",
            "",
        ]
    unfinished = [r for r in rows if r["status"] != "finished"]
    if unfinished:
        names = "; ".join(f"{r['algorithm']} ({r['status']})" for r in unfinished)
        lines += [f"**Not finished:** {names}. They take no part in choosing the best.", ""]
    lines += [
        "## The answer",
        "",
        *answer_lines(answers, c),
        "",
        ANSWER_NOTE.format(first=first.title),
        "",
    ]
    if asked:
        lines += [
            "## Asked comparisons (`--versus A B`)",
            "",
            *answer_lines(asked, c),
            "",
            "The same measures and tests as the answer, for the pairs the command named "
            "(`final_versus.csv`).",
            "",
        ]
    lines += [
        "## Every algorithm",
        "",
        f"![final]({figure})",
        "",
        f"Mean over runs of each run's mean over episodes 1–{n}, ± {c} Student-t CI over "
        "runs; success shares (of episodes during learning; after learning, of each run's "
        "evaluation episodes) with Wilson intervals over runs, which stay inside [0, 1]. "
        "`final.csv` holds every cell's mean, interval and n.",
        "",
        *summary_lines(rows, n, c),
        "",
    ]
    if paper_error:
        lines += [
            "## The paper's figures on these runs",
            "",
            f"Fig. 5–9 were not drawn: {_md(paper_error)}.",
            "",
        ]
    elif paper:
        lines += [
            "## The paper's figures on these runs",
            "",
            f"Fig. 5–9 and the paper's table of measures, from the same jobs: "
            f"[{paper}]({paper}) (Fig. 9 holds the three after-learning evaluations).",
            "",
        ]
    return "\n".join(lines)


def write_final_report(
    paths: Sequence[str | Path],
    out: str | Path | None = None,
    confidence: float = 0.95,
    paper: Callable[[Path, str | None], Path] | None = None,
    versus: Sequence[tuple[str, str]] = (),
) -> Path:
    """Draw ``final.png`` and write ``final.md``, ``final.csv`` and ``final_answer.csv``;
    returns the path of ``final.md``. For the homing world, ``paper(folder, focus)`` also writes
    the paper's Fig. 5–9 report of the same jobs into ``paper/`` (focus: the paper-faithful hs's
    folder name), and ``final.md`` links it. ``versus``: further (A, B) pairs to test, "A is
    better than B", by label or folder name."""
    if not 0 < confidence < 1:
        raise ReportError(f"--confidence must lie in (0, 1), got {confidence}")
    jobs = load_jobs(paths)
    n = episodes_n(jobs)
    pairs = asked(jobs, versus)  # a name that matches no job stops here, before anything is written
    out = Path(out) if out else jobs[0].path.parent / "report"
    out.mkdir(parents=True, exist_ok=True)
    rows = summary_rows(jobs, n, confidence)
    answers = answer(jobs, n, confidence)
    versus_rows = answer(jobs, n, confidence, pairs) if pairs else None
    fig = draw(rows, n, confidence)
    fig.savefig(out / "final.png", dpi=110)
    plt.close(fig)
    write_csvs(rows, answers, out, versus_rows)
    path = out / "final.md"
    path.write_text(markdown(rows, answers, jobs, n, confidence, "final.png", None, versus_rows))
    if paper is not None and all(is_homing(j) for j in jobs):  # after final.md: it stands alone
        hs = paper_hs(jobs)
        link = error = None
        try:
            link = paper(out / "paper", hs.path.name if hs else None).relative_to(out).as_posix()
        except ReportError as err:
            error = str(err)
        path.write_text(
            markdown(rows, answers, jobs, n, confidence, "final.png", link, versus_rows, error)
        )
    return path
