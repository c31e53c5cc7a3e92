"""The command tree: ``sharedsteer NOUN VERB``, one help style, and the old spellings (docs/cli.md).

Walks the whole parser tree: every command listed in ``--help``, every old spelling parsed into the
same arguments and the same handler with one deprecation line, no reST markup or "(default: None)"
in any help, every number's unit and default stated, one placeholder style.
"""

from __future__ import annotations

import argparse
import inspect
import re
import subprocess
import sys

import pytest

from sharedsteer.cli._commands import REMOVED_IN, Deprecated
from sharedsteer.cli._common import DIMENSIONLESS
from sharedsteer.cli.main import build_parser, main

PARSER = build_parser()

# every command of the tree, as docs/cli.md lists them
NEW = {
    "analysis": ["metrics", "glmm", "lmm", "poisson", "anova", "ratings"],
    "automation": ["nmpc", "evasion", "evasion-path"],
    "demo": [],
    "dyad": ["design", "simulate", "map", "identify"],
    "fmu": ["export"],
    "interaction": ["estimate-setpoint"],
    "log": ["info", "recover"],
    "model": ["tire", "bicycle"],
    "rackforce": ["estimate", "decompose", "compare", "replica", "compensate", "export-c", "from-can", "live"],
    "rig": ["emulate"],
    "road": ["import", "export"],
    "scenario": ["run", "drive"],
    "study": ["run", "status", "report", "validate", "trace", "power", "sweep", "session"],
    "wheel": ["list", "calibrate"],
}

# old spelling -> new spelling, and arguments enough to parse (the files that must exist are this
# test file: parsing checks only that they exist)
HERE = __file__
DEPRECATED = [
    ("simulate", "scenario run", ["--out", "x.parquet", "--seed", "3"]),
    ("drive", "scenario drive", ["--scheme", "manual", "--wheel", "udp", "--out", "x.parquet"]),
    ("sweep", "study sweep", ["--out", "d", "--values", "0,6"]),
    ("session", "study session", ["ch2", "--out", "d", "--wheel", "keyboard"]),
    ("rig-emulator", "rig emulate", ["--port", "28600"]),
    ("export fmu", "fmu export", ["--model", "steering", "--out", "s.fmu"]),
    ("analyze metrics", "analysis metrics", ["--trajectory", HERE, "--centerline", HERE, "--obstacles", HERE]),
    ("analyze glmm", "analysis glmm", ["--data", HERE, "--formula", "hit ~ scheme", "--group", "participant"]),
    ("analyze lmm", "analysis lmm", ["--data", HERE, "--formula", "y ~ x", "--group", "g"]),
    ("analyze poisson", "analysis poisson", ["--data", HERE, "--formula", "n ~ x"]),
    ("analyze anova", "analysis anova", ["--data", HERE, "--formula", "y ~ x"]),
    ("analyze ratings", "analysis ratings", ["--data", HERE]),
]
OLD_NOUNS = ("simulate", "drive", "sweep", "session", "rig-emulator", "export", "analyze")


def _children(parser):
    """(name, parser, listed) of the sub-commands of ``parser``; listed: shown in its ``--help``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            shown = {a.dest for a in action._choices_actions}
            for name, child in action.choices.items():
                yield name, child, name in shown


def _walk(parser, path=()):
    yield path, parser
    for name, child, _ in _children(parser):
        yield from _walk(child, path + (name,))


ALL = list(_walk(PARSER))


def _listed(parser) -> list[str]:
    return [name for name, _, listed in _children(parser) if listed]


def test_the_help_lists_every_noun_and_verb_and_no_old_spelling():
    assert sorted(_listed(PARSER)) == sorted(NEW)
    nouns = dict((name, child) for name, child, _ in _children(PARSER))
    for noun, verbs in NEW.items():
        assert _listed(nouns[noun]) == verbs, noun
        text = nouns[noun].format_help()
        for verb in verbs:
            assert re.search(rf"^\s+{re.escape(verb)}\b", text, re.M), (noun, verb)
    top = PARSER.format_help()
    for old in OLD_NOUNS:
        assert not re.search(rf"^\s+{re.escape(old)}\s", top, re.M), old


@pytest.mark.parametrize("old, new, rest", DEPRECATED, ids=[o for o, _, _ in DEPRECATED])
def test_an_old_spelling_parses_to_the_same_arguments_and_handler_and_warns(old, new, rest, capsys):
    a_old, a_new = build_parser().parse_args(old.split() + rest), build_parser().parse_args(new.split() + rest)
    assert isinstance(a_old.func, Deprecated) and not isinstance(a_new.func, Deprecated)
    assert inspect.unwrap(a_old.func) is inspect.unwrap(a_new.func)
    strip = lambda ns: {k: v for k, v in vars(ns).items() if k not in ("func", "command", "verb") and not k.endswith("_command")}
    assert strip(a_old) == strip(a_new)
    ran = []
    a_old.func.__wrapped__ = lambda args: ran.append(args) or 7  # this parse's handler only
    assert a_old.func(a_old) == 7 and ran == [a_old]
    assert capsys.readouterr().err == f"sharedsteer {old} is deprecated; use sharedsteer {new} (removed in {REMOVED_IN})\n"


def test_every_command_of_an_old_noun_is_deprecated_and_no_new_one_is():
    for path, parser in ALL:
        func = parser.get_default("func")
        if not path or func is None:
            continue
        old = path[0] in OLD_NOUNS
        assert isinstance(func, Deprecated) == old, path


def test_an_old_spelling_runs_end_to_end_with_one_line_on_stderr(tmp_path, capsys):
    data = tmp_path / "r.csv"
    data.write_text("participant,scheme,driving_satisfaction,trust_in_automation,awareness_of_automation,"
                    "perceived_control\n" + "".join(f"P{i},{'ab'[i % 2]},{1 + i % 5},{1 + (2 * i) % 5},"
                                                    f"{1 + (3 * i) % 5},{1 + (i * i) % 5}\n" for i in range(12)))
    assert main(["analysis", "ratings", "--data", str(data), "--json"]) == 0
    new = capsys.readouterr()
    assert main(["analyze", "ratings", "--data", str(data), "--json"]) == 0
    old = capsys.readouterr()
    assert old.out == new.out and new.err == ""
    assert old.err == (f"sharedsteer analyze ratings is deprecated; use sharedsteer analysis ratings "
                       f"(removed in {REMOVED_IN})\n")


def test_an_unknown_command_lists_only_the_new_spellings(capsys):
    assert main(["simulat"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'simulat'" in err
    listed = re.search(r"\(choose from (.*)\)$", err.strip()).group(1)
    assert sorted(w.strip("'") for w in listed.split(", ")) == sorted(NEW)
    assert main(["study", "sweeep"]) == 2
    assert "(choose from 'run', 'status', 'report', 'validate', 'trace', 'power', 'sweep', 'session')" in capsys.readouterr().err


def test_a_noun_alone_prints_its_help_and_exits_2(capsys):
    for noun in (n for n, verbs in NEW.items() if verbs):
        assert main([noun]) == 2
        assert "VERB" in capsys.readouterr().out


# --- help texts ---------------------------------------------------------------------------------

def test_no_help_has_rest_markup_or_a_default_of_none():
    for path, parser in ALL:
        text = parser.format_help()
        assert "`" not in text, (path, [ln for ln in text.splitlines() if "`" in ln])
        assert "(default: None)" not in text, path
        assert "==SUPPRESS==" not in text, path
        assert ":func:" not in text and ":mod:" not in text, path


def _options(parser):
    return [a for a in parser._actions if not isinstance(a, (argparse._SubParsersAction, argparse._HelpAction,
                                                             argparse._VersionAction))]


def _help_of(parser, action) -> str:
    return parser._get_formatter()._expand_help(action) if action.help else ""


def _has_word(text: str, word: str) -> bool:
    return re.search(rf"(?<![\w^]){re.escape(word)}(?![\w^])", text) is not None


def test_every_number_option_states_its_unit_and_its_default():
    numbers, missing = 0, []
    for path, parser in ALL:
        for a in _options(parser):
            name = f"{' '.join(path)} {(a.option_strings or [a.dest])[-1]}"
            assert a.type not in (int, float), f"{name}: a bare {a.type.__name__}; use a type of cli._common"
            unit = getattr(a.type, "unit", None)
            if unit is None:
                continue
            numbers += 1
            text = _help_of(parser, a)
            if unit == DIMENSIONLESS:
                if "dimensionless" not in text:
                    missing.append(f"{name}: a pure number; its help must say dimensionless")
            elif unit == "":
                if a.type.__name__ not in ("integer", "integers"):  # a count, an index, a seed, a port
                    missing.append(f"{name}: a real number without a unit; give real(UNIT) or DIMENSIONLESS")
            elif not _has_word(text, unit):
                missing.append(f"{name}: help does not name its unit {unit!r}: {text!r}")
            if a.option_strings and not a.required and "default" not in text.lower():
                missing.append(f"{name}: help does not say its default: {text!r}")
    assert missing == []
    assert numbers > 100


def test_placeholders_have_one_style():
    upper = re.compile(r"^[A-Z][A-Z0-9_]*([=:,.][A-Z0-9_.,]*)*$")
    bad = []
    for path, parser in ALL:
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                want = "COMMAND" if not path else "VERB"
                if a.metavar != want:
                    bad.append(f"{' '.join(path)}: sub-commands shown as {a.metavar}, not {want}")
                continue
            if isinstance(a, (argparse._HelpAction, argparse._VersionAction)) or a.nargs == 0:
                continue
            if a.metavar is None and a.choices is not None:
                continue  # argparse shows the choices, {a,b,c}
            shown = a.metavar if a.metavar is not None else (a.dest.upper() if a.option_strings else a.dest)
            if not upper.match(shown):
                bad.append(f"{' '.join(path)} {(a.option_strings or [a.dest])[-1]}: {shown}")
    assert bad == []


def test_the_help_formatter_adds_a_default_only_where_it_says_something():
    from sharedsteer.cli._commands import HelpFormatter

    p = argparse.ArgumentParser(formatter_class=HelpFormatter)
    p.add_argument("--a", default=3, help="three")
    p.add_argument("--b", default=4, help="four (default: four)")
    p.add_argument("--c", required=True, help="needed")
    p.add_argument("--d", default=None, help="maybe")
    p.add_argument("--e", action="store_true", help="flag")
    text = " ".join(p.format_help().split())
    assert "three (default: 3)" in text and "four (default: four)" in text and "(default: 4)" not in text
    assert "needed (default" not in text and "maybe (default" not in text and "flag (default" not in text


def test_the_docs_call_only_the_new_spellings():
    """Every command written in README.md and docs/*.md (in code) is a command of the tree, in its new
    spelling; only the table of old spellings in docs/cli.md names the old ones."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    call = re.compile(r"(?:^|`)sharedsteer ([a-z][\w-]*)(?: ([a-z][\w-]*))?", re.M)
    bad, seen = [], 0
    for page in pages:
        text = page.read_text(encoding="utf-8")
        if page.name == "cli.md":  # leave out the table of old spellings
            start = text.index("## Old spellings")
            text = text[:start] + text[text.index("\n## ", start + 1):]
        for m in call.finditer(text):
            seen += 1
            noun, verb = m.group(1), m.group(2)
            if noun not in NEW:
                bad.append(f"{page.name}: sharedsteer {noun}")
            elif NEW[noun] and verb is not None and verb not in NEW[noun]:
                bad.append(f"{page.name}: sharedsteer {noun} {verb}")
    assert bad == []
    assert seen > 40


def test_building_the_parser_loads_no_numba():
    # `sharedsteer --help` builds the whole tree; the --scheme choices come from schemes.ids, not from
    # the registry, whose torque laws import numba (about 0.4 s, docs/architecture.md)
    code = ("import sys; from sharedsteer.cli.main import build_parser; p = build_parser(); "
            "import sharedsteer.schemes as s; "
            "print('numba' in sys.modules, 'sharedsteer.schemes.registry' in sys.modules, len(s.SCHEME_IDS))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False", "9"]


def test_building_the_parser_loads_neither_the_study_runner_nor_pandas():
    # the executor options' default trial function is read from sharedsteer.studies, not from
    # the runner (pandas and pyarrow: 0.2-0.35 s of every `sharedsteer --help`)
    code = ("import sys; from sharedsteer.cli.main import build_parser; p = build_parser(); "
            "loaded = [m in sys.modules for m in ('pandas', 'pyarrow')]; "
            "from sharedsteer.studies import DEFAULT_TRIAL_FUNCTION as d; "
            "import sharedsteer.studies.runner as r; "
            "print(*loaded, r.DEFAULT_TRIAL_FUNCTION is d)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False", "True"]
