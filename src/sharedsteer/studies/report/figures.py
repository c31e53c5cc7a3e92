"""The figures of the study report, in the forms of Figs. 2.4-2.10 (Chapter 2) and 3.8-3.13 (Chapter 3).

The numbers (hit percentages, means with standard errors, the pairwise tests of the models, the
published values) are gathered here; the drawing is :mod:`sharedsteer.analysis.figures`. Each
figure is written as PNG and SVG into the report's ``figures/`` directory.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from sharedsteer.analysis.descriptive import mean_band, mean_se
from sharedsteer.analysis.figures import bar_figure, save_figure, timeseries_figure, trajectory_figure
from sharedsteer.studies.protocol import SCHEMES_WITHOUT_AUTOMATION
from sharedsteer.studies.published import CHAPTER3_MEANS, published_hits
from sharedsteer.studies.report.fits import ModelReport
from sharedsteer.studies.report.labels import BEHAVIOR_LABELS, FAULT_LABELS, scheme_label
from sharedsteer.studies.results import (BEHAVIORS, CH2_BASELINE, CH2_METRICS, CH2_SHARED, CH3_SCHEMES, FAULTS,
                                         METRICS, order_levels, shared_schemes)

__all__ = ["ReportFigure", "ch2_figures", "ch3_figures"]


@dataclasses.dataclass(frozen=True)
class ReportFigure:
    """A figure of the report: its id, title, caption and the files written."""

    name: str
    title: str
    caption: str
    png: Path
    svg: Path


def _flat_comparisons(model: ModelReport | None, factor, within_factor, groups, series, by_group: bool):
    """``(i, j, p_adjusted)`` of the pairwise rows that a bar panel shows (flat indices g*S+s)."""
    if model is None or not model.estimable:
        return []
    out = []
    S = len(series)
    for r in model.pairwise:
        if r["factor"] != factor:
            continue
        w = r["within"] or {}
        if within_factor is None and w:
            continue
        if within_factor is not None and list(w) != [within_factor]:
            continue
        if by_group:  # bars of `factor` are the series, one group per level of within_factor
            if within_factor is None:
                continue
            g = groups.index(w[within_factor]) if w[within_factor] in groups else None
            if g is None or r["level_a"] not in series or r["level_b"] not in series:
                continue
            out.append((g * S + series.index(r["level_a"]), g * S + series.index(r["level_b"]), r["p_adjusted"]))
        else:  # one bar per group (levels of factor)
            if r["level_a"] not in groups or r["level_b"] not in groups:
                continue
            out.append((groups.index(r["level_a"]) * S, groups.index(r["level_b"]) * S, r["p_adjusted"]))
    return out


def _hit_pct(sub):
    n = len(sub)
    return (100.0 * sub["hit"].sum() / n if n else math.nan), (f"{int(sub['hit'].sum())}/{n}" if n else "")


def ch2_figures(study, models, out_dir, published, encounters) -> list[ReportFigure]:
    obs = study.obstacles
    shared = shared_schemes(obs)
    faults = [f for f in FAULTS if (obs["fault"] == f).any()]
    sh = obs[obs["scheme"].isin(shared)]
    hits = next((m for m in models if m.title.startswith("Obstacle Hits")), None)
    figs = []
    if shared and faults:
        def one_level(factor, levels, labels):
            vals, labs, pub = [], [], []
            for lv in levels:
                v, lab = _hit_pct(sh[sh[factor] == lv])
                vals.append([v])
                labs.append([lab])
                # the published percentage of the same margin: summed over the other factor
                cells = [(lv, f) for f in FAULTS] if factor == "scheme" else [(s, lv) for s in shared]
                ps = [p for p in (published_hits(2, s, f) for s, f in cells) if p] if published else []
                pub.append([100.0 * sum(p[0] for p in ps) / sum(p[1] for p in ps) if ps else math.nan])
            return {"groups": [labels(lv) for lv in levels], "series": [""], "values": vals, "labels": labs,
                    "published": pub, "ylabel": "obstacles hit (%)",
                    "comparisons": _flat_comparisons(hits, factor, None, levels, [""], False)}

        p1 = one_level("scheme", shared, scheme_label)
        p1["title"] = "(a) by control condition"
        p2 = one_level("fault", faults, FAULT_LABELS.get)
        p2["title"] = "(b) by fault condition"
        figs.append(_save(bar_figure([p1, p2], title="Percent obstacle hits"), out_dir, "fig2_4_hits",
                          "Fig. 2.4: Percent obstacle hits", "Percent obstacles hit by control condition (a) and "
                          "fault condition (b), shared conditions; stars: Holm-adjusted pairwise GLMM tests "
                          "(* p < .05, ** p < .01, *** p < .001); black diamonds: published (spec)."))
        figs.append(_save(bar_figure(_grouped_hit_panels(sh, shared, faults, hits, published)),
                          out_dir, "fig2_5_hits_grouped", "Fig. 2.5: Percent obstacle hits, simple effects",
                          "(a) each fault condition grouped by control condition, (b) each control condition "
                          "grouped by fault condition; stars: Holm-adjusted pairwise tests within the group."))
    for metric, (num1, num2) in zip(CH2_METRICS, (("2_7", "2_8"), ("2_9", "2_10"))):
        name, unit, k = METRICS[metric]
        model = next((m for m in models if m.title.startswith(name)), None)
        if not (shared and faults):
            break
        p = []
        for factor, levels, labels, tag in (("scheme", shared, scheme_label, "(a) by control condition"),
                                           ("fault", faults, FAULT_LABELS.get, "(b) by fault condition")):
            ms = [mean_se(sh.loc[sh[factor] == lv, metric] * k) for lv in levels]
            p.append({"title": tag, "groups": [labels(lv) for lv in levels], "series": [""],
                      "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms],
                      "ylabel": f"{name} ({unit})",
                      "comparisons": _flat_comparisons(model, factor, None, levels, [""], False)})
        figs.append(_save(bar_figure(p, title=f"Mean {name}"), out_dir, f"fig{num1}_{metric}",
                          f"Fig. {num1.replace('_', '.')}: Mean {name}",
                          f"Mean {name} ({unit}) +-1 standard error by control (a) and fault condition (b); "
                          "stars: Holm-adjusted pairwise LMM tests."))
        panels = []
        for outer, inner, ofac, ifac, olab, ilab, tag in (
                (shared, faults, "scheme", "fault", scheme_label, FAULT_LABELS.get, "(a) fault grouped by control"),
                (faults, shared, "fault", "scheme", FAULT_LABELS.get, scheme_label, "(b) control grouped by fault")):
            vals, errs = [], []
            for o in outer:
                ms = [mean_se(sh.loc[(sh[ofac] == o) & (sh[ifac] == i), metric] * k) for i in inner]
                vals.append([m[0] for m in ms])
                errs.append([m[1] for m in ms])
            panels.append({"title": tag, "groups": [olab(o) for o in outer], "series": [ilab(i) for i in inner],
                           "values": vals, "errors": errs, "ylabel": f"{name} ({unit})",
                           "comparisons": _flat_comparisons(model, ifac, ofac, outer, inner, True)})
        figs.append(_save(bar_figure(panels, title=f"Mean {name}, simple effects"), out_dir,
                          f"fig{num2}_{metric}_grouped", f"Fig. {num2.replace('_', '.')}: Mean {name}, simple effects",
                          f"Mean {name} ({unit}) +-1 standard error; stars: Holm-adjusted pairwise tests within "
                          "the group."))
    if encounters:
        figs.append(_trajectory(encounters, study, out_dir, "fig2_6_trajectories",
                                "Fig. 2.6: Trajectories around the obstacles",
                                "Lateral offset from the centerline around each obstacle per control and fault "
                                "condition: black line 50th percentile, band 5th-95th percentile, grey lines "
                                "individual trajectories (capped), obstacles to scale in red."))
    return figs


def _grouped_hit_panels(sh, shared, faults, hits, published):
    panels = []
    for outer, inner, ofac, ifac, olab, ilab, tag in (
            (shared, faults, "scheme", "fault", scheme_label, FAULT_LABELS.get, "(a) fault grouped by control"),
            (faults, shared, "fault", "scheme", FAULT_LABELS.get, scheme_label, "(b) control grouped by fault")):
        vals, labs, pub = [], [], []
        for o in outer:
            row_v, row_l, row_p = [], [], []
            for i in inner:
                v, lab = _hit_pct(sh[(sh[ofac] == o) & (sh[ifac] == i)])
                row_v.append(v)
                row_l.append(lab)
                s, f = (o, i) if ofac == "scheme" else (i, o)
                pv = published_hits(2, s, f) if published else None
                row_p.append(100.0 * pv[0] / pv[1] if pv else math.nan)
            vals.append(row_v)
            labs.append(row_l)
            pub.append(row_p)
        panels.append({"title": tag, "groups": [olab(o) for o in outer], "series": [ilab(i) for i in inner],
                       "values": vals, "labels": labs, "published": pub, "ylabel": "obstacles hit (%)",
                       "comparisons": _flat_comparisons(hits, ifac, ofac, outer, inner, True)})
    return panels


def ch3_figures(study, models, out_dir, published, encounters) -> list[ReportFigure]:
    obs = study.obstacles
    schemes = order_levels(obs["scheme"], CH3_SCHEMES)
    figs = []
    # Fig. 3.9: groups are the obstacle types, bars the schemes
    groups = [g for g in (("intended", "Intended / Manual"), ("idle", "Idle"), ("adversarial", "Adversarial"))
              if (obs["automation_behavior"].isin(["intended", "manual"] if g[0] == "intended" else [g[0]])).any()]
    vals, labs, pub, comps = [], [], [], []
    S = len(schemes)
    for gi, (b, _) in enumerate(groups):
        sel = obs["automation_behavior"].isin(["intended", "manual"] if b == "intended" else [b])
        rv, rl, rp = [], [], []
        for s in schemes:
            v, lab = _hit_pct(obs[sel & (obs["scheme"] == s)])
            rv.append(v)
            rl.append(lab)
            pv = published_hits(3, s, "manual" if s == "manual" and b == "intended" else b) if published else None
            rp.append(100.0 * pv[0] / pv[1] if pv else math.nan)
        vals.append(rv)
        labs.append(rl)
        pub.append(rp)
        title = ("Obstacle Hits, intended automation / Manual Driving" if b == "intended"
                 else f"Obstacle Hits, {b} automation")
        model = next((m for m in models if m.title == title), None)
        for (i, j, p) in _flat_comparisons(model, "scheme", None, schemes, [""], False):
            comps.append((gi * S + i, gi * S + j, p))  # i, j are scheme indices here (S = 1 above)
    if groups and schemes:
        figs.append(_save(bar_figure([{"title": "", "groups": [g[1] for g in groups],
                                       "series": [scheme_label(s) for s in schemes], "values": vals,
                                       "labels": labs, "published": pub, "ylabel": "obstacles hit (%)",
                                       "comparisons": comps}], title="Percent obstacle hits"),
                          out_dir, "fig3_9_hits", "Fig. 3.9: Percent obstacle hits",
                          "Hits/obstacles above each bar; stars: Bonferroni-adjusted pairwise tests (Poisson for "
                          "intended / manual, GLMM for idle and adversarial; * p < .05, ** p < .01, *** p < .001); "
                          "black diamonds: published (spec)."))
    main = obs[obs["automation_behavior"].isin(["intended", "manual"])]

    def metric_panel(metric, tag):
        name, unit, k = METRICS[metric]
        model = next((m for m in models if m.title.startswith(name)), None)
        present = [s for s in schemes if main.loc[main["scheme"] == s, metric].notna().any()]
        ms = [mean_se(main.loc[main["scheme"] == s, metric] * k) for s in present]
        pubv = [[CHAPTER3_MEANS.get(s, {}).get(metric, math.nan) if published else math.nan] for s in present]
        return {"title": f"{tag} {name}", "groups": [scheme_label(s) for s in present], "series": [""],
                "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms], "published": pubv,
                "ylabel": f"{name} ({unit})",
                "comparisons": _flat_comparisons(model, "scheme", None, present, [""], False)}

    for name, metrics, title in (("fig3_10_excursion", ("peak_excursion", "excursion_time"), "Fig. 3.10"),
                                 ("fig3_12_steering", ("peak_steering_angle", "peak_driver_setpoint"), "Fig. 3.12"),
                                 ("fig3_13_torque_lag", ("peak_driver_torque", "driver_lag"), "Fig. 3.13")):
        panels = [metric_panel(m, f"({chr(97 + i)})") for i, m in enumerate(metrics)]
        if name == "fig3_13_torque_lag" and study.survey is not None:
            item = next((it for it in sorted(study.survey["item"].unique()) if "control" in str(it)), None)
            if item is not None:
                model = next((m for m in models if m.title == f"Survey rating: {item}"), None)
                present = order_levels(study.survey["scheme"], CH3_SCHEMES)
                per = study.survey[study.survey["item"] == item]
                ms = [mean_se(per.loc[per["scheme"] == s, "rating"]) for s in present]
                panels.append({"title": f"(c) rating: {item}", "groups": [scheme_label(s) for s in present],
                               "series": [""], "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms],
                               "ylabel": "rating (1-5)",
                               "comparisons": _flat_comparisons(model, "scheme", None, present, [""], False)})
        panels = [p for p in panels if p["groups"]]
        if panels:
            figs.append(_save(bar_figure(panels), out_dir, name, f"{title}: Means with standard errors",
                              "Means +-1 standard error (intended automation / Manual Driving); stars: "
                              "Bonferroni-adjusted pairwise tests; black diamonds: published (spec) means."))
    if encounters:
        figs.append(_trajectory(encounters, study, out_dir, "fig3_8_trajectories",
                                "Fig. 3.8: Trajectories around the obstacles",
                                "Lateral offset from the road centerline around each obstacle per evasion scheme "
                                "and automation behavior: individual trajectories (grey, capped), median and "
                                "5th-95th percentile band; obstacles to scale in red; hits/obstacles and N."))
        fig = _steering_figure(encounters, schemes)
        if fig is not None:
            figs.append(_save(fig, out_dir, "fig3_11_steering_torque",
                              "Fig. 3.11: Steering angle and torque trajectories",
                              "Mean steering angle theta_S (solid), automation setpoint theta_A (dashed), driver "
                              "setpoint theta_H (dash-dot) and driver / automation torque, intended automation and "
                              "Manual Driving, aligned at reaching the obstacle station and folded into the "
                              "evasion direction; shaded: 95 % confidence interval of the mean."))
    return figs


def _trajectory(encounters, study, out_dir, name, title, caption) -> ReportFigure:
    level = "fault" if study.chapter == 2 else "automation_behavior"
    preferred = CH2_SHARED + CH2_BASELINE if study.chapter == 2 else CH3_SCHEMES
    schemes = order_levels([e.scheme for e in encounters], preferred)
    levels = order_levels([e.level for e in encounters], FAULTS if study.chapter == 2 else BEHAVIORS)
    labels = dict(FAULT_LABELS) if study.chapter == 2 else dict(BEHAVIOR_LABELS)
    if study.chapter == 3:  # Manual Driving is compared with intended automation (Fig. 3.8)
        labels["intended"] = labels["manual"] = "Intended / Manual"
        levels = list(dict.fromkeys(["intended" if lv == "manual" else lv for lv in levels]))
    obs = study.obstacles
    cells = []
    for s in schemes:
        for lv in levels:
            same = ("intended", "manual") if study.chapter == 3 and lv == "intended" else (lv,)
            es = [e for e in encounters if e.scheme == s and e.level in same]
            if not es:
                continue
            allrows = obs[(obs["scheme"] == s) & obs[level].isin(same)]
            shapes = list(dict.fromkeys(e.obstacle for e in es))
            cells.append({"row": scheme_label(s), "column": labels.get(lv, lv), "station": es[0].station,
                          "offsets": np.vstack([e.offset for e in es]),
                          "obstacles": [(0.0, o, a, b) for (o, a, b) in shapes],
                          "inset": study.chapter == 3,
                          "text": f"hits {int(allrows['hit'].sum())}/{len(allrows)}, "
                                  f"N = {allrows['participant'].nunique()}, plotted {len(es)}"})
    fig = trajectory_figure(cells, columns=list(dict.fromkeys(labels.get(lv, lv) for lv in levels)),
                            rows=[scheme_label(s) for s in schemes], title=title)
    return _save(fig, out_dir, name, title, caption)


def _steering_figure(encounters, schemes):
    panels = []
    for s in schemes:
        es = [e for e in encounters if e.scheme == s and e.level in ("intended", "manual") and e.signals]
        if not es:
            continue
        t = es[0].time
        for group, channels, ylabel in (
                ("angles", (("steering_angle", "theta_S", "-", "C0"), ("automation_setpoint", "theta_A", "--", "C1"),
                            ("driver_setpoint", "theta_H", "-.", "C2")), "angle (deg)"),
                ("torques", (("driver_torque", "tau_H", "-.", "C2"), ("automation_torque", "tau_A", "--", "C1")),
                 "torque (N m)")):
            lines = []
            for ch, lab, style, color in channels:
                if s in SCHEMES_WITHOUT_AUTOMATION and ch.startswith("automation"):
                    continue  # logged for reference only: no automation acts on the wheel
                rows = [e.signals[ch] for e in es if ch in e.signals]
                if rows:
                    mean, lo, hi = mean_band(np.vstack(rows))
                    lines.append({"label": f"{lab} (n = {len(rows)})", "mean": mean, "low": lo, "high": hi,
                                  "style": style, "color": color})
            if lines:
                panels.append({"title": f"{scheme_label(s)}: {group}", "ylabel": ylabel, "time": t, "lines": lines})
    if not panels:
        return None
    return timeseries_figure(panels, columns=2, title="Steering angle and torque trajectories")


def _save(fig, out_dir, name, title, caption) -> ReportFigure:
    png, svg = save_figure(fig, out_dir, name)
    return ReportFigure(name, title, caption, png, svg)
