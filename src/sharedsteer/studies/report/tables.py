"""The tables of the study report: Tables 2.2-2.5 (Chapter 2) or the Chapter 3 results.

Each :class:`Table` holds display strings with units in its header; the published values of the
spec (:mod:`sharedsteer.studies.published`) stand beside the study's where asked.
"""

from __future__ import annotations

import dataclasses

from sharedsteer.analysis.descriptive import mean_se
from sharedsteer.studies.published import CHAPTER3_MEANS, published_hits
from sharedsteer.studies.report.labels import BEHAVIOR_LABELS, FAULT_LABELS, format_number, scheme_label
from sharedsteer.studies.results import (BEHAVIORS, CH2_BASELINE, CH2_METRICS, CH3_METRICS, CH3_SCHEMES, FAULTS,
                                         METRICS, StudyData, order_levels, shared_schemes)

__all__ = ["Table", "study_tables"]


@dataclasses.dataclass(frozen=True)
class Table:
    """A report table: ``header`` (with units) and ``rows`` of display strings."""

    id: str
    title: str
    header: tuple
    rows: tuple
    note: str = ""


def _hits(h: int, n: int) -> tuple[str, str]:
    return (f"{h}/{n}", f"{100.0 * h / n:.1f}") if n else ("–", "–")


def _published_sum(chapter, schemes, levels):
    """The published hits of the cells ``schemes x levels``, summed, as ``"h/n (p %)"``."""
    vals = [published_hits(chapter, s, lv) for s in schemes for lv in levels]
    vals = [v for v in vals if v is not None]
    if not vals:
        return "–"
    h, n = sum(v[0] for v in vals), sum(v[1] for v in vals)
    return f"{h}/{n} ({100.0 * h / n:.1f} %)"


def _hit_table(obs, tid, title, schemes, factor, levels, labels, chapter, published, total_row):
    header = ["control condition" if chapter == 2 else "evasion scheme"]
    for lv in [*levels, None]:
        name = labels[lv] if lv is not None else ("All fault conditions" if chapter == 2 else "All behaviors")
        header += [f"{name}: obstacles hit (hits/obstacles)", f"{name}: hits (%)"]
        if published:
            header.append(f"{name}: published (spec) (hits/obstacles, %)")
    rows = []
    for s in [*schemes, *([None] if total_row else [])]:
        sub = obs if s is None else obs[obs["scheme"] == s]
        row = [scheme_label(s) if s is not None else "All control conditions"]
        for lv in [*levels, None]:
            cell = sub if lv is None else sub[sub[factor] == lv]
            row += list(_hits(int(cell["hit"].sum()), len(cell)))
            if published:
                cells = levels if lv is None else [lv]
                if chapter == 3 and "intended" in cells:
                    cells = [*cells, "manual"]  # the spec files Manual Driving under its own level
                row.append(_published_sum(chapter, schemes if s is None else [s], list(dict.fromkeys(cells))))
        rows.append(tuple(row))
    return Table(tid, title, tuple(header), tuple(rows))


def _mean_table(obs, metric, tid, title, schemes, factor, levels, labels, total_row):
    name, unit, k = METRICS[metric]
    header = ["control condition"]
    columns = [*levels, None] if len(levels) > 1 else list(levels)  # "All" repeats a single level
    for lv in columns:
        lab = labels[lv] if lv is not None else "All fault conditions"
        header += [f"{lab}: mean ({unit})", f"{lab}: S.E. ({unit})", f"{lab}: n (obstacles)"]
    rows = []
    for s in [*schemes, *([None] if total_row else [])]:
        sub = obs if s is None else obs[obs["scheme"] == s]
        row = [scheme_label(s) if s is not None else "All control conditions"]
        for lv in columns:
            cell = sub if lv is None else sub[sub[factor] == lv]
            m, se, n = mean_se(cell[metric] * k)
            row += [format_number(m), format_number(se), str(n)]
        rows.append(tuple(row))
    return Table(tid, title, tuple(header), tuple(rows),
                 note="S.E. is the standard error of the cell's obstacle values (sample SD / sqrt(n)); "
                      "means skip obstacles hit and metrics that do not apply.")


def study_tables(study: StudyData, *, published: bool = True) -> list[Table]:
    """The tables of the report: Tables 2.2-2.5 (Chapter 2) or the Chapter 3 results."""
    obs = study.obstacles
    tables = []
    if study.chapter == 2:
        shared = shared_schemes(obs)
        base = [s for s in CH2_BASELINE if s in set(obs["scheme"])]
        sh = obs[obs["scheme"].isin(shared)]
        bs = obs[obs["scheme"].isin(base)]
        if shared:
            tables.append(_hit_table(sh, "table-2-2", "Table 2.2: Obstacle Hits for each Control Sharing Condition "
                                     "separated by Fault Conditions", shared, "fault", FAULTS, FAULT_LABELS, 2,
                                     published, True))
        if base:
            tables.append(_hit_table(bs, "table-2-3", "Table 2.3: Obstacle Hits for Baseline Conditions separated "
                                     "by Fault Conditions", base, "fault", FAULTS, FAULT_LABELS, 2, published, False))
        for metric, num in zip(CH2_METRICS, ("2.4", "2.5")):
            name = METRICS[metric][0]
            if shared:
                tables.append(_mean_table(sh, metric, f"table-{num.replace('.', '-')}",
                                          f"Table {num}: Means and Standard Errors of {name} for the Control "
                                          "Sharing Conditions separated by Fault Conditions",
                                          shared, "fault", FAULTS, FAULT_LABELS, True))
            if base:
                tables.append(_mean_table(bs[bs["fault"] == "none"], metric, f"table-{num.replace('.', '-')}-baseline",
                                          f"Table {num} (baseline): {name}, No Fault", base, "fault", ("none",),
                                          FAULT_LABELS, False))
        return tables
    schemes = order_levels(obs["scheme"], CH3_SCHEMES)
    # Manual Driving is compared with intended automation (3.3.1.1.1, Fig. 3.9): one column
    grouped = obs.assign(automation_behavior=obs["automation_behavior"].replace("manual", "intended"))
    behaviors = [b for b in BEHAVIORS if (grouped["automation_behavior"] == b).any()]
    labels = {**BEHAVIOR_LABELS, "intended": "Intended / Manual"}
    tables.append(_hit_table(grouped, "table-3-hits", "Obstacle Hits by evasion scheme and automation behavior "
                             "(3.3.1.1, Fig. 3.9)", schemes, "automation_behavior", behaviors, labels, 3,
                             published, False))
    main = obs[obs["automation_behavior"].isin(["intended", "manual"])]
    header = ["evasion scheme"]
    for m in CH3_METRICS:
        name, unit, _ = METRICS[m]
        header += [f"{name}: mean ({unit})", f"{name}: S.E. ({unit})", f"{name}: n (obstacles)"]
        if published and any(m in v for v in CHAPTER3_MEANS.values()):
            header.append(f"{name}: published (spec) mean ({unit})")
    rows = []
    for s in schemes:
        sub = main[main["scheme"] == s]
        row = [scheme_label(s)]
        for m in CH3_METRICS:
            mean, se, n = mean_se(sub[m] * METRICS[m][2])
            row += [format_number(mean), format_number(se), str(n)]
            if published and any(m in v for v in CHAPTER3_MEANS.values()):
                v = CHAPTER3_MEANS.get(s, {}).get(m)
                row.append(format_number(v) if v is not None else "–")
        rows.append(tuple(row))
    tables.append(Table("table-3-metrics", "Means and Standard Errors of the trajectory and steering metrics "
                        "(intended automation / Manual Driving; 3.3.1.2-3.3.2.4)", tuple(header), tuple(rows),
                        note="S.E. is the standard error of the obstacle values (sample SD / sqrt(n)); Excursion "
                             "and Take-over Time do not apply to Manual Driving."))
    if study.survey is not None:
        items = sorted(study.survey["item"].unique())
        header = ["evasion scheme"] + [h for it in items
                                       for h in (f"{it}: mean (1-5)", f"{it}: S.E. (1-5)", f"{it}: n (participants)")]
        rows = []
        for s in order_levels(study.survey["scheme"], CH3_SCHEMES):
            row = [scheme_label(s)]
            for it in items:
                g = study.survey[(study.survey["scheme"] == s) & (study.survey["item"] == it)]
                mean, se, n = mean_se(g["rating"])
                row += [format_number(mean), format_number(se), str(n)]
            rows.append(tuple(row))
        tables.append(Table("table-3-survey", "Subjective ratings (3.3.3; 1 Very Low - 5 Very High)", tuple(header),
                            tuple(rows)))
    return tables
