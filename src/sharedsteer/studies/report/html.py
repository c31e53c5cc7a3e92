"""The HTML of the study report, from the Jinja2 template ``report.html.j2`` (package data).

Python gathers the values and formats the numbers (:mod:`sharedsteer.studies.report.labels`);
the template holds the markup, with autoescaping on (:mod:`sharedsteer.studies.html`).
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from sharedsteer import __version__
from sharedsteer.analysis.figures import significance_stars
from sharedsteer.studies.html import environment, png_data_uri, stylesheet
from sharedsteer.studies.report.figures import ReportFigure
from sharedsteer.studies.report.labels import format_effect, format_p, format_statistic, level_label
from sharedsteer.studies.report.tables import Table
from sharedsteer.studies.results import StudyData

__all__ = ["report_html", "header_rows"]



def _within(within: dict) -> str:
    """The level a pairwise family is taken within (``fault = No Fault``), ``all`` for none."""
    return ", ".join(f"{k} = {level_label(v)}" for k, v in within.items()) or "all"


_ENV = environment(p_value=format_p, stars=significance_stars, statistic=format_statistic, level=level_label,
                   effect=format_effect, within=_within)


def header_rows(header) -> list[list[dict]]:
    """A table header as HTML rows of ``{text, colspan, rowspan}``: one row, or two when headers
    read ``"group: column"`` (the spec's layout: the fault or behavior spans its columns).

    Examples
    --------
    >>> [[c["text"] for c in row] for row in header_rows(["scheme", "A: n", "A: %", "B: n"])]
    [['scheme', 'A', 'B'], ['n', '%', 'n']]
    """
    split = [h.split(": ", 1) if ": " in h else [None, h] for h in header]
    if all(g is None for g, _ in split):
        return [[{"text": h, "colspan": None, "rowspan": 1} for h in header]]
    top, sub, i = [], [], 0
    while i < len(split):
        g, name = split[i]
        if g is None:
            top.append({"text": name, "colspan": None, "rowspan": 2})
            i += 1
            continue
        j = i
        while j < len(split) and split[j][0] == g:
            sub.append({"text": split[j][1], "colspan": None, "rowspan": 1})
            j += 1
        top.append({"text": g, "colspan": j - i, "rowspan": 1})
        i = j
    return [top, sub]


def _figure(f: ReportFigure) -> dict:
    return {"name": f.name, "title": f.title, "caption": f.caption, "data_uri": png_data_uri(f.png),
            "png_href": (Path("figures") / f.png.name).as_posix(), "png_name": f.png.name,
            "svg_href": (Path("figures") / f.svg.name).as_posix(), "svg_name": f.svg.name}


def report_html(study: StudyData, tables: list[Table], models: list, figures: list[ReportFigure], notes: list,
                csv_name: str, published: bool, validation: Path | None = None, power_html: str = "") -> str:
    """The report page: contents, tables, statistical tests, figures (inlined PNG), power, notes.

    ``power_html`` is the power analysis section (:func:`sharedsteer.studies.power_report.power_section_html`),
    inserted as it is; everything else is escaped.
    """
    trials = study.summary.get("trials") or {}
    return _ENV.get_template("report.html.j2").render(
        css=stylesheet("report"), name=study.name, chapter=study.chapter,
        study_dir=str(study.study_dir), participants=study.obstacles["participant"].nunique(),
        obstacles=len(study.obstacles), trials=", ".join(f"{v} {k}" for k, v in trials.items()) or "unknown",
        version=__version__, written=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        csv_name=csv_name, published=published, validation=None if validation is None else validation.name,
        power_html=power_html,
        tables=[{"id": t.id, "title": t.title, "note": t.note, "rows": t.rows, "header_rows": header_rows(t.header)}
                for t in tables],
        models=models, figures=[_figure(f) for f in figures], notes=notes)
