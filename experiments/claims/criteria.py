"""Issue 8's criteria, recomputed from each regime's runs.csv: the claims table.

Usage: python experiments/claims/criteria.py   # reads experiments/claims/<study>/runs.csv, writes claims.md

and, for a study run in parts, its runs.csv with every part's rows (the regime's whole
table) and, where its target moves, its target_moves.png over every part's runs (from the
parts' merged metrics.csv and evaluations.csv, which stay out of git: drawn where they are
present).

Every study folder of experiments/claims/ that has a runs.csv is read (attempt 1: sparse,
hazard, stationary, nonstationary; attempt 2: sparse_fading, hazard_fading,
stationary_fading, and stationary_fading_one_learner, its rerun on the one learner (issue
46); attempt 3: nonstationary_arbitration; attempt 4:
nonstationary_reliability, in parts; attempt 5: stationary_successor, with (i)'s and (iii)'s
rows from stationary); a regime whose study has not run is listed as such, and a comparison
of two conditions is undecided until each has its 20 runs. The criteria are the README's, fixed before any
run:

* stationary: >= 95% of the runs of every condition competent at the final evaluation
  (final_success_rate >= the study's competent_success, 0.9), with its own evaluation policy;
  and the value maps of the conditions with cues: median gate_value_contrast > 0 and median
  gps_denied_value_contrast < 0, each by a one-sided Wilcoxon signed-rank test (p < 0.05);
* sparse: paper_pavlovian needs >= 1.3x fewer real env-steps to competence than
  paper_instrumental (medians; a run never competent counts as needing more than any
  competent one), one-sided Mann-Whitney p < 0.05;
* hazard: paper_pavlovian's hazard_entries_first_quarter >= 30% below paper_instrumental's
  (medians, one-sided p < 0.05), and competent at the end as often (at most one run of 20
  fewer);
* nonstationary: paper_full's recompetence_episodes >= 2x below paper_instrumental's
  (medians, one-sided p < 0.05), and its median w_rise_after_switch >= 0.3.

The effect size is the rank-biserial correlation r = 1 - 2 U / (n1 n2), positive where the
condition the claim favours has the smaller values.
"""

from __future__ import annotations

import csv
import math
import statistics
from pathlib import Path

from scipy import stats

HERE = Path(__file__).resolve().parent
COMPETENT = 0.9
ALPHA = 0.05
#: The studies of each regime, in the order of the attempts.
STUDIES = {
    "stationary": [
        "stationary",
        "stationary_fading",
        "stationary_fading_one_learner",
        "stationary_successor",
    ],
    "sparse": ["sparse", "sparse_fading"],
    "hazard": ["hazard", "hazard_fading"],
    "nonstationary": ["nonstationary", "nonstationary_arbitration", "nonstationary_reliability"],
}


#: Studies that train some conditions only: the others' rows come from an earlier study
#: whose runs of them have the same configs.
REUSED = {"stationary_successor": ("stationary", ("paper_instrumental", "paper_dyna"))}
#: Studies run in parts (part files that extend the study file, each with its own folder,
#: one session of this machine each): their rows are the parts'.
PARTS = {
    "nonstationary_reliability": [
        "parts/nonstationary_reliability_instrumental",
        "parts/nonstationary_reliability_pavlovian",
        "parts/nonstationary_reliability_dyna",
        *(f"parts/nonstationary_reliability_full_seeds{seeds}" for seeds in ("0-4", "5-9", "10-14", "15-19")),
    ],
    **{
        study: [
            f"parts/{study}_{condition}_seeds{seeds}"
            for condition in ("dyna", "full")
            for seeds in ("0-9", "10-19")
        ]
        for study in ("hazard_fading", "sparse_fading")
    },
}
#: Runs per condition that a comparison between conditions needs (seeds 0-19).
SEEDS = 20


def read_runs(study: str) -> dict[str, list[dict]] | None:
    """runs.csv of ``study`` (or of its :data:`PARTS`) grouped by condition, with the rows
    :data:`REUSED` names (None: not run yet)."""
    paths = [HERE / name / "runs.csv" for name in (study, *PARTS.get(study, ()))]
    paths = [path for path in paths if path.exists()]
    if not paths:
        return None
    # One row per (condition, seed): the study's own runs.csv of a study in parts holds its
    # parts' rows too (write_study_runs), and the parts' own rows come last and win.
    by_run: dict[tuple[str, str], dict] = {}
    for path in paths:
        with path.open(newline="") as handle:
            by_run.update({(row["condition"], row["seed"]): row for row in csv.DictReader(handle)})
    grouped: dict[str, list[dict]] = {}
    for row in by_run.values():
        grouped.setdefault(row["condition"], []).append(row)
    if study in REUSED:
        source, conditions = REUSED[study]
        earlier = read_runs(source) or {}
        grouped.update({c: earlier[c] for c in conditions if c in earlier})
    return grouped


def write_study_runs(study: str) -> Path:
    """Write every run of a study in parts, its own and its parts', to the study's runs.csv
    (one row per run, conditions in FOUR_CONDITIONS' order, then by seed), so that the
    regime's folder holds its whole table."""
    runs = read_runs(study) or {}
    order = {condition: i for i, condition in enumerate(FOUR_CONDITIONS)}
    rows = sorted(
        (row for rows in runs.values() for row in rows),
        key=lambda row: (order.get(row["condition"], len(order)), row["condition"], int(row["seed"])),
    )
    from pavrl.files import atomic_write_csv

    return atomic_write_csv(
        HERE / study / "runs.csv", rows, list(dict.fromkeys(key for row in rows for key in row))
    )


def combined_target_moves(study: str) -> Path | None:
    """pavrl.plots' target-moves figure of a study run in parts, over the runs of all its
    parts so far, in the study's own folder (None: the target never moves, or a part's merged
    metrics are not on this machine)."""
    from pavrl.plots import draw_target_moves
    from pavrl.study.aggregate import read_csv
    from pavrl.training.config import load_config

    # The study's own folder trained runs only where its aggregation left a metrics.csv: its
    # runs.csv alone may be write_study_runs' copy of the parts' rows.
    folders = [HERE / study] if (HERE / study / "metrics.csv").exists() else []
    folders += [HERE / name for name in PARTS[study] if (HERE / name / "runs.csv").exists()]
    configs = [path for folder in folders for path in sorted(folder.glob("runs/*/config.yaml"))]
    if not configs or not load_config(configs[0]).env.target_switch_episodes:
        return None
    if any(not (folder / name).exists() for folder in folders for name in ("metrics.csv", "evaluations.csv")):
        return None
    metrics = [row for folder in folders for row in read_csv(folder / "metrics.csv")]
    evaluations = [row for folder in folders for row in read_csv(folder / "evaluations.csv")]
    return draw_target_moves(metrics, evaluations, load_config(configs[0]), HERE / study / "target_moves.png")


def column(rows: list[dict], key: str, missing: float = math.inf) -> list[float]:
    """The values of ``key`` (empty cells: ``missing``, e.g. never competent)."""
    return [float(r[key]) if r.get(key) not in ("", None) else missing for r in rows]


def one_sided(smaller: list[float], larger: list[float]) -> tuple[float, float]:
    """One-sided Mann-Whitney p that ``smaller`` tends to be below ``larger``, and r."""
    test = stats.mannwhitneyu(smaller, larger, alternative="less")
    return float(test.pvalue), 1.0 - 2.0 * float(test.statistic) / (len(smaller) * len(larger))


def competent_fraction(rows: list[dict]) -> float:
    return sum(v >= COMPETENT for v in column(rows, "final_success_rate", 0.0)) / len(rows)


def show(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:g}"


def fold(a: float, b: float) -> str:
    """``a`` / ``b`` as "1.40x" (a never-competent median is infinite)."""
    if math.isinf(a) and not math.isinf(b):
        return "unbounded"
    if math.isinf(b) or b == 0:
        return "undefined"
    return f"{a / b:.2f}x"


#: The conditions every regime compares, and those with cues whose value maps are judged.
FOUR_CONDITIONS = ("paper_instrumental", "paper_pavlovian", "paper_dyna", "paper_full")
CUED_CONDITIONS = ("paper_pavlovian", "paper_full", "paper_pavlovian_fixed")


def value_maps(condition: str, rows: list[dict]) -> tuple[str, str, str, str, str, str]:
    """The value-map criterion of one condition: median gate contrast > 0 and median
    GPS-denied contrast < 0, each by a one-sided Wilcoxon signed-rank test (p < 0.05)."""
    gate = column(rows, "gate_value_contrast", math.nan)
    denied = column(rows, "gps_denied_value_contrast", math.nan)
    gate, denied = [v for v in gate if not math.isnan(v)], [v for v in denied if not math.isnan(v)]
    if not gate or not denied:
        return (f"{condition}'s value maps", "no value-map contrasts in runs.csv", "-", "-", "-", "undecided")
    p_gate = float(stats.wilcoxon(gate, alternative="greater").pvalue)
    p_denied = float(stats.wilcoxon(denied, alternative="less").pvalue)
    holds = statistics.median(gate) > 0 and statistics.median(denied) < 0 and max(p_gate, p_denied) < ALPHA
    return (
        f"{condition}'s value map (what its bias ranks) higher at the gates, lower in GPS-denied "
        "cells, than around them",
        f"median contrast {statistics.median(gate):+.3g} at the gates, {statistics.median(denied):+.3g} "
        "in GPS-denied cells",
        "Wilcoxon signed-rank, one-sided",
        f"{p_gate:.3g}, {p_denied:.3g}",
        "-",
        "holds" if holds else "fails",
    )


def judge(regime: str, runs: dict[str, list[dict]]) -> list[tuple[str, str, str, str, str, str]]:
    """(claim, measured, test, p, effect size, verdict) rows of ``regime``'s criteria."""
    if regime == "stationary":
        out = []
        for condition, rows in runs.items():
            if condition in FOUR_CONDITIONS:
                share = competent_fraction(rows)
                verdict = "holds" if share >= 0.95 else "fails"
                measured = f"{share:.0%} of {len(rows)}"
                out.append((f"{condition} competent at the end", measured, "-", "-", "-", verdict))
            if condition in CUED_CONDITIONS:
                out.append(value_maps(condition, rows))
        for condition in FOUR_CONDITIONS:
            if condition not in runs:
                out.append((f"{condition} competent at the end", "not run yet", "-", "-", "-", "undecided"))
        return out
    if regime in ("sparse", "hazard"):
        pav, ins = runs.get("paper_pavlovian"), runs.get("paper_instrumental")
        if not pav or not ins:
            return [("(ii) against (i)", "a condition is missing", "-", "-", "-", "undecided")]
        if min(len(pav), len(ins)) < SEEDS:
            so_far = f"{len(pav)} and {len(ins)} of {SEEDS} runs so far"
            return [("(ii) against (i)", so_far, "-", "-", "-", "undecided")]
        key = "env_steps_to_competence" if regime == "sparse" else "hazard_entries_first_quarter"
        a, b = column(pav, key), column(ins, key)
        p, r = one_sided(a, b)
        ma, mb = statistics.median(a), statistics.median(b)
        if regime == "sparse":
            ratio_ok = not math.isinf(ma) and (math.isinf(mb) or mb / ma >= 1.3)
            ever = [sum(not math.isinf(v) for v in values) for values in (a, b)]
            measured = (
                f"median {show(ma)} against {show(mb)} env-steps: {fold(mb, ma)} fewer; ever "
                f"competent {ever[0]} of {len(a)} against {ever[1]} of {len(b)}"
            )
            claim = "(ii) reaches competence in >= 1.3x fewer real env-steps than (i)"
            verdict = "holds" if ratio_ok and p < ALPHA else "fails"
            return [(claim, measured, "Mann-Whitney, one-sided", f"{p:.3g}", f"r = {r:.2f}", verdict)]
        cut = 1.0 - ma / mb if mb else 0.0
        fewer = competent_fraction(ins) - competent_fraction(pav)
        as_often = fewer * len(pav) <= 1.0 + 1e-9
        measured = (
            f"median {ma:g} against {mb:g} entries ({cut:.0%} fewer); competent at the end "
            f"{competent_fraction(pav):.0%} against {competent_fraction(ins):.0%}"
        )
        verdict = "holds" if cut >= 0.3 and p < ALPHA and as_often else "fails"
        claim = "(ii) enters GPS-denied cells >= 30% less in the first quarter, competent as often"
        return [(claim, measured, "Mann-Whitney, one-sided", f"{p:.3g}", f"r = {r:.2f}", verdict)]
    full, ins = runs.get("paper_full"), runs.get("paper_instrumental")
    if not full or not ins or min(len(full), len(ins)) < SEEDS:
        runs_so_far = f"{len(full or ())} and {len(ins or ())} of {SEEDS} runs so far"
        return [("(iv) against (i)", runs_so_far, "-", "-", "-", "undecided")]
    a, b = column(full, "recompetence_episodes"), column(ins, "recompetence_episodes")
    p, r = one_sided(a, b)
    ma, mb = statistics.median(a), statistics.median(b)
    rises = column(full, "w_rise_after_switch", math.nan)
    rise = statistics.median([v for v in rises if not math.isnan(v)] or [math.nan])
    return [
        (
            "(iv) regains competence after a move >= 2x sooner than (i)",
            f"median {show(ma)} against {show(mb)} episodes: {fold(mb, ma)} sooner",
            "Mann-Whitney, one-sided",
            f"{p:.3g}",
            f"r = {r:.2f}",
            "holds" if mb >= 2 * ma and p < ALPHA else "fails",
        ),
        (
            "(iv)'s median w rises >= 0.3 within 5 episodes of a move",
            f"{rise:.3f}",
            "-",
            "-",
            "-",
            "holds" if rise >= 0.3 else "fails",
        ),
    ]


def main() -> None:
    lines = [
        "# The claims table (recomputed by criteria.py from each study's runs.csv)",
        "",
        "| regime | study | claim | measured | test | p | effect size | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for regime, studies in STUDIES.items():
        for study in studies:
            runs = read_runs(study)
            if runs is None:
                lines.append(f"| {regime} | {study} | - | not run yet | - | - | - | undecided |")
                continue
            for row in judge(regime, runs):
                lines.append(f"| {regime} | [{study}]({study}/) | " + " | ".join(row) + " |")
    text = "\n".join(lines) + "\n"
    (HERE / "claims.md").write_text(text)
    print(text)
    for study in PARTS:
        print(f"wrote {write_study_runs(study).relative_to(HERE)}")
        figure = combined_target_moves(study)
        if figure is not None:
            print(f"wrote {figure.relative_to(HERE)}")


if __name__ == "__main__":
    main()
