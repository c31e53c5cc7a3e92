"""Power analysis and sample-size planning of a study, in silico (``docs/studies.md``, Power).

The question a researcher asks before recruiting anyone: with n participants, how likely is the
study's own analysis to detect each effect? For every test that ``sharedsteer study report``
reports (:func:`sharedsteer.studies.report.analyse_study`: the GLMM of the hits, the LMMs of
the continuous metrics, Poisson regression and survey ANOVAs of Chapter 3; their main effects,
interaction, simple main effects and pairwise comparisons with their Holm or Bonferroni
adjustment) the power at each size is the share of replicated studies in which it rejects at
``alpha``, with a Clopper-Pearson 95 % Monte Carlo interval.

Method
------
1. **Pool.** A pool of synthetic participants is simulated once per design through the study
   runner (each participant's whole protocol; resumable; serial, process pool or Dask): a study
   directory ``DIR/pool`` with ``pool_size`` participants (per group for a between design).
2. **Resampling.** A replicated study of size n draws n participants from the pool with
   replacement (within each group, and within each automation-fault half of a group, so the
   protocol's balance is kept); a participant drawn twice enters as two participants. The
   assumption: the synthetic participants of a design are independent and identically
   distributed given the protocol, so the pool is a sample of the population the study would
   recruit from, and the replicated studies are bootstrap samples of it. For sizes well below
   the pool this approximates fresh studies; ``fresh=True`` simulates every replicated study
   from scratch instead, to check it.
3. **Fits.** Every replicated study is analysed exactly as ``study report`` would (the same
   function). A fit with a separated cell (a cell without, or with only, events: its estimate
   diverges and its Wald test cannot reject) is tested by likelihood ratio against the model
   refitted under each hypothesis (``separated="lr"``, the default;
   :func:`sharedsteer.analysis.stats.likelihood_ratio_when_separated`), or counted as a failed
   fit (``separated="fail"``, the spec's Wald tests only). A model that cannot be fitted, or a
   test missing from a fitted model (an interaction left out for an empty cell), counts as a
   failed fit: it is reported per effect and size, and counts as not detected. The fits run in
   chunks of replications on the same executors as the pool; finished chunks are kept in
   ``DIR/fits/`` and skipped on a rerun.
4. **Calibration.** A null design, in which the scheme has no effect by construction, measures
   the type-I error of every test of the scheme (with its interval): between design, two groups
   drawn from the pool of one group (``null_scheme``); within design, the scheme labels of each
   participant's runs of the shared conditions permuted at random (exchangeable runs). A test
   whose type-I interval lies above ``alpha`` is flagged anti-conservative.

Every replicated study draws from its own random stream, keyed by the seed, the design (power
or null), the size and the replication number, so results do not depend on the executor or on
how the replications are chunked.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from sharedsteer.analysis.stats import likelihood_ratio_when_separated, run_random_effect
from sharedsteer.errors import InputError
from sharedsteer.studies import catalog
from sharedsteer.studies.catalog import trials_frame
from sharedsteer.studies.power_report import write_power_outputs
from sharedsteer.studies.protocol import Condition, StudyDefinition, derive_seed, load_study
from sharedsteer.studies.report import analyse_study
from sharedsteer.studies.results import load_study as load_study_dir
from sharedsteer.studies.runner import (DEFAULT_TRIAL_FUNCTION, _progress, connect_scheduler, model_fingerprint,
                                       run_study)

__all__ = ["RUN_EFFECT", "SEPARATED", "PowerResult", "Pool", "parse_sizes", "run_power", "pool_strata", "draw_study", "study_effects",
           "replicate_effects",
           "clopper_pearson", "power_summary", "DEFAULT_POOL_SIZE", "POWER_TARGETS"]

DEFAULT_POOL_SIZE = 64
"""Participants in the pool (per group for a between design), chosen: four times the published
16 per group, so replicated studies up to 32 per group draw from a pool twice their size."""
POWER_TARGETS = (0.8, 0.9)
SATTERTHWAITE = "[Satterthwaite df]"
"""Suffix of the LMM tests repeated with Satterthwaite denominator df (the correction offered
where the residual df of the spec's analysis is anti-conservative)."""
RUN_EFFECT = "[run effect, Satterthwaite df]"
"""Suffix of the mixed-model tests repeated with a random intercept per run within each
participant (``run_effect``): the correction for obstacles of one run that share more than their
participant, which makes the within-participant scheme tests of Chapter 2 anti-conservative. The
LMM rows use Satterthwaite df; the hit GLMM rows (no df to correct) are Wald chi-square tests, or
likelihood-ratio tests when the fit is separated, as in the first pass."""
CHUNK = 25
"""Replications per unit of work (chosen: a few seconds of fits; the unit of resumption)."""
_STREAM = {"power": 21, "null": 22}  # random streams apart from the protocol's (protocol.py)
_SHARED_EXCLUDED = ("manual", "automatic")  # within design: the Chapter 2 baselines


# --------------------------------------------------------------------------------------------
# input


def parse_sizes(text: str | Sequence[int]) -> tuple[int, ...]:
    """``"6,11,16,24"`` -> ``(6, 11, 16, 24)``; InputError naming a bad item.

    >>> parse_sizes("16,8")
    (8, 16)
    """
    items = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    out = []
    for item in items:
        try:
            v = int(item)
        except (TypeError, ValueError):
            raise InputError(f"--sizes item {item!r} is not an integer; give participants (per group for a "
                             "between design), e.g. --sizes 6,11,16,24") from None
        if v < 2:
            raise InputError(f"--sizes item {v} is below 2; a random intercept needs at least 2 participants")
        out.append(v)
    if not out or len(set(out)) != len(out):
        raise InputError(f"--sizes must list distinct sizes, got {text!r}")
    return tuple(sorted(out))


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a binomial proportion ``k / n``.

    >>> clopper_pearson(0, 10)[0], round(clopper_pearson(10, 10)[0], 4)
    (0.0, 0.6915)
    """
    # lazy: scipy's submodules cost 0.2-2 s each at import (docs/architecture.md)
    from scipy import stats as sps

    if n <= 0:
        return (math.nan, math.nan)
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(sps.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(sps.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


# --------------------------------------------------------------------------------------------
# the pool and the replicated studies


@dataclass(frozen=True)
class Pool:
    """The simulated participants a replicated study draws from.

    Attributes
    ----------
    study : StudyData
        The pool's study directory as ``study report`` reads it.
    design : str
        ``within`` or ``between``.
    strata : dict
        ``(group, fault) -> tuple of participant ids``: group None for a within design, fault
        the participant's automation fault (idle/adversarial) or None.
    excluded : tuple of str
        Participants left out because some of their trials did not complete.
    """

    study: Any
    design: str
    strata: dict
    excluded: tuple


def pool_strata(study, design: str, complete: set | None = None) -> tuple[dict, tuple]:
    """Group the pool's participants by group and automation fault (see :class:`Pool`)."""
    obs = study.obstacles.dropna(subset=["participant"])
    participants = sorted(set(obs["participant"]))
    excluded = tuple(p for p in participants if complete is not None and p not in complete)
    strata: dict = {}
    by_p = obs.groupby("participant")
    for pid in participants:
        if pid in excluded:
            continue
        rows = by_p.get_group(pid)
        group = None if design == "within" else str(rows["scheme"].iloc[0])
        fault = None
        if "automation_behavior" in rows.columns:
            faults = sorted(set(rows["automation_behavior"]) & {"idle", "adversarial"})
            fault = faults[0] if faults else None
        strata.setdefault((group, fault), []).append(pid)
    return {k: tuple(v) for k, v in sorted(strata.items(), key=lambda kv: (str(kv[0][0]), str(kv[0][1])))}, excluded


def _split(n: int, parts: int, rng: np.random.Generator) -> list[int]:
    """``n`` split into ``parts`` counts differing by at most one (the extra ones at random)."""
    extra = set(rng.permutation(parts)[: n % parts].tolist())
    return [n // parts + (i in extra) for i in range(parts)]


def draw_study(pool: Pool, size: int, rng: np.random.Generator, *, null_scheme: str | None = None):
    """One replicated study drawn from the pool, as a ``StudyData`` for ``analyse_study``.

    Parameters
    ----------
    pool : Pool
    size : int
        Participants (per group for a between design).
    rng : numpy.random.Generator
        The replicated study's own stream.
    null_scheme : str, optional
        Draw the null design instead (module docstring): between, two groups ``<scheme>_A`` and
        ``<scheme>_B`` of ``size`` each from the pool of that group; within, the scheme labels of
        each drawn participant's shared runs permuted.

    Returns
    -------
    StudyData
        Participants renamed ``R001..``; a pool participant drawn twice enters twice.
    """
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    obs = pool.study.obstacles
    by_group: dict = {}
    for (group, fault), ids in pool.strata.items():
        by_group.setdefault(group, []).append((fault, ids))
    if pool.design == "between" and null_scheme is not None:
        if null_scheme not in by_group:
            raise InputError(f"null scheme {null_scheme!r} is not a group of the pool; groups: "
                             f"{', '.join(map(str, by_group))}")
        plan = [(f"{null_scheme}_A", by_group[null_scheme]), (f"{null_scheme}_B", by_group[null_scheme])]
    else:
        plan = [(g, strata) for g, strata in by_group.items()]
    picks: list[tuple[str, str | None]] = []  # (pool participant, label of its group or None)
    for label, strata in plan:
        counts = _split(size, len(strata), rng)
        for (fault, ids), k in zip(strata, counts):
            picks += [(ids[int(i)], label) for i in rng.integers(0, len(ids), k)]
    positions = _row_positions(pool)
    idx = np.concatenate([positions[pid] for pid, _ in picks])
    lengths = [len(positions[pid]) for pid, _ in picks]
    new_ids = np.array([f"R{i + 1:03d}" for i in range(len(picks))], dtype=object)
    frame = obs.iloc[idx].reset_index(drop=True)
    frame["participant"] = np.repeat(new_ids, lengths)
    frame["run_id"] = frame["participant"].to_numpy(dtype=object) + "-" + frame["run_id"].astype(str).to_numpy(dtype=object)
    if pool.design == "between" and null_scheme is not None:
        frame["scheme"] = np.repeat(np.array([label for _, label in picks], dtype=object), lengths)
    elif pool.design == "within" and null_scheme is not None:
        frame = pd.concat([_permute_runs(rows, rng) for _, rows in frame.groupby("participant", sort=True)],
                          ignore_index=True)
    renamed = {new: pick for new, pick in zip(new_ids, picks)}
    survey = None
    if pool.study.survey is not None:
        sv = pool.study.survey
        parts = []
        for new, (pid, label) in renamed.items():
            rows = sv[sv["participant"] == pid]
            if len(rows):
                rows = rows.assign(participant=new)
                if label is not None and null_scheme is not None:
                    rows = rows.assign(scheme=label)
                parts.append(rows)
        survey = pd.concat(parts, ignore_index=True) if parts else None
    return dataclasses.replace(pool.study, obstacles=frame, survey=survey, runs=None)


def _row_positions(pool: Pool) -> dict:
    """Participant -> positions of its rows in the pool's obstacle table (computed once)."""
    cached = getattr(pool, "_positions", None)
    if cached is None:
        codes = pool.study.obstacles["participant"]
        cached = {pid: np.flatnonzero((codes == pid).fillna(False).to_numpy(dtype=bool))
                  for ids in pool.strata.values() for pid in ids}
        object.__setattr__(pool, "_positions", cached)  # a cache on a frozen dataclass
    return cached


def _permute_runs(rows, rng):
    """A participant's shared runs with their scheme labels permuted (the within null design)."""
    shared = ~rows["scheme"].isin(_SHARED_EXCLUDED)
    runs = rows.loc[shared].groupby("run_id", sort=True)["scheme"].first()
    labels = dict(zip(runs.index, runs.to_numpy()[rng.permutation(len(runs))]))
    rows = rows.copy()
    rows.loc[shared, "scheme"] = rows.loc[shared, "run_id"].map(labels)
    return rows


def study_effects(study, *, separated: str = "lr", run_effect: bool = False) -> dict[str, dict[str, Any]]:
    """Every test of ``analyse_study(study)`` as ``effect id -> {model, kind, p, failed, reason,
    scheme, lr}``: ``p`` the (adjusted, for pairwise comparisons) p value, None when the fit
    failed; ``scheme`` whether the test is about the scheme factor (its null holds in the null
    design); ``lr`` whether a separated fit was tested by likelihood ratio (``separated="lr"``;
    with ``"fail"`` a separated fit is a failed fit). With ``run_effect`` the term tests and
    simple effects of the LMMs and of the hit GLMMs are repeated with a random intercept per run
    (suffix :data:`RUN_EFFECT`)."""
    _check_separated(separated)
    out: dict[str, dict[str, Any]] = {}
    with warnings.catch_warnings(), likelihood_ratio_when_separated(separated == "lr"):
        warnings.simplefilter("ignore")  # fits record what is worth reading
        models = analyse_study(study)
    for m in models:
        if " without " in m.title:
            continue  # a supplementary test the report adds only when a scheme has no hits
        sep = [w for w in m.warnings if "separation" in w]
        lr = bool(sep) and m.estimable and any(t.get("kind") == "lr" for t in m.tests)
        failed = not m.estimable or (bool(sep) and not lr)
        reason = m.reason if not m.estimable else (sep[0] if sep and not lr else "")
        base = {"model": m.title, "failed": failed, "reason": reason, "lr": lr}
        for t in m.tests:
            out[f"{m.title}: {t['term']}"] = dict(base, kind="test", p=None if failed else t["p"],
                                                  scheme="scheme" in t["term"].split(":"))
            if "p_satterthwaite" in t:  # the correction offered for the LMM's residual df
                out[f"{m.title}: {t['term']} {SATTERTHWAITE}"] = dict(
                    base, kind="test", p=None if failed else t["p_satterthwaite"],
                    scheme="scheme" in t["term"].split(":"))
        for s in m.simple_effects:
            key = f"{m.title}: {s['factor']} within {s['within']} = {s['level']}"
            out[key] = dict(base, kind="simple_effect", p=None if failed else s["p"], scheme=s["factor"] == "scheme")
            if "p_satterthwaite" in s:
                out[f"{key} {SATTERTHWAITE}"] = dict(base, kind="simple_effect", scheme=s["factor"] == "scheme",
                                                     p=None if failed else s["p_satterthwaite"])
        for r in m.pairwise:
            within = "".join(f" within {k} = {v}" for k, v in (r["within"] or {}).items())
            pair = " vs ".join(sorted([str(r["level_a"]), str(r["level_b"])]))
            out[f"{m.title}: {r['factor']} {pair}{within}"] = dict(
                base, kind="pairwise", p=None if failed else r["p_adjusted"], scheme=r["factor"] == "scheme",
                adjustment=m.adjustment)
        if not m.estimable:
            out[f"{m.title}: (model)"] = dict(base, kind="model", p=None, scheme=True)
    if run_effect:
        out.update(_run_effect_tests(study, separated))
    return out


def _run_effect_tests(study, separated: str = "lr") -> dict[str, dict[str, Any]]:
    """The mixed-model tests of ``analyse_study`` refitted with a random intercept per run (the
    run id of each obstacle, :func:`sharedsteer.analysis.stats.run_random_effect`): the LMMs
    with Satterthwaite df, the hit GLMMs with Wald tests or, when separated and ``separated`` is
    ``"lr"``, likelihood-ratio tests (a separated fit under ``"fail"`` is a failed fit, as in
    the first pass). A model that is not estimable is left out: the first pass reports it."""
    obs = study.obstacles
    with (warnings.catch_warnings(), likelihood_ratio_when_separated(separated == "lr"),
          run_random_effect(obs["run_id"].astype(str))):
        warnings.simplefilter("ignore")
        models = analyse_study(study)
    out: dict[str, dict[str, Any]] = {}
    for m in models:
        if not m.estimable or " without " in m.title:
            continue  # its failure is reported by the first pass (as is the supplementary test)
        if "p_satterthwaite" in m.tests[0]:  # an LMM
            base = {"model": m.title, "failed": False, "reason": "", "lr": False}
            col = "p_satterthwaite"
        elif m.model.startswith("GLMM"):
            sep = [w for w in m.warnings if "separation" in w]
            lr = bool(sep) and any(t.get("kind") == "lr" for t in m.tests)
            failed = bool(sep) and not lr
            base = {"model": m.title, "failed": failed, "reason": sep[0] if failed else "", "lr": lr}
            col = "p"
        else:
            continue  # Poisson, ANOVA: no random effect to add
        for t in m.tests:
            out[f"{m.title}: {t['term']} {RUN_EFFECT}"] = dict(base, kind="test", p=None if base["failed"] else t[col],
                                                             scheme="scheme" in t["term"].split(":"))
        for e in m.simple_effects:
            out[f"{m.title}: {e['factor']} within {e['within']} = {e['level']} {RUN_EFFECT}"] = dict(
                base, kind="simple_effect", p=None if base["failed"] else e[col], scheme=e["factor"] == "scheme")
    return out


SEPARATED = ("lr", "fail")
"""How a separated GLMM or Poisson fit is tested: likelihood ratio, or counted as a failed fit."""


def _check_separated(separated: str) -> None:
    if separated not in SEPARATED:
        raise InputError(f"--separated must be one of {', '.join(SEPARATED)} (likelihood-ratio tests of a "
                         f"separated fit, or count it as failed), got {separated!r}")


# --------------------------------------------------------------------------------------------
# work units: chunks of replications, run in a worker


@lru_cache(maxsize=4)
def _load_pool(pool_dir: str, design: str) -> Pool:
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    study = load_study_dir(pool_dir)
    # plain object columns: pandas' Arrow-backed strings cost more than the fits when every
    # replicated study re-reads them (factor levels, patsy)
    obs = study.obstacles.copy()
    for c in obs.columns:
        if pd.api.types.is_string_dtype(obs[c]) and not pd.api.types.is_object_dtype(obs[c]):
            obs[c] = obs[c].astype(object).where(obs[c].notna(), None)
    study = dataclasses.replace(study, obstacles=obs)
    runs = trials_frame(pool_dir)
    runs = runs.dropna(subset=["participant"])
    done = runs.groupby("participant")["status"].apply(lambda s: bool((s == "completed").all()))
    strata, excluded = pool_strata(study, design, set(done.index[done]))
    if not strata:
        raise InputError(f"the pool {pool_dir} has no participant whose trials all completed; rerun the power "
                         "analysis to retry its failed trials")
    return Pool(study, design, strata, excluded)


def pool_digest(pool: Pool) -> str:
    """SHA-256 (hex, 16 digits) of what a replicated study can draw from ``pool``: every obstacle
    row of its complete participants and the strata they are drawn by.

    A finished chunk of fits is reused only for the pool it was drawn from (:func:`run_power`):
    a rerun with another ``--pool``, or with a pool that has since gained or changed
    participants, fits again instead of mixing two pools in one power estimate.
    """
    # lazy: pandas costs 0.5 s at import (docs/architecture.md)
    import pandas as pd

    obs = pool.study.obstacles
    h = hashlib.sha256(pd.util.hash_pandas_object(obs.reset_index(drop=True), index=True).to_numpy().tobytes())
    h.update(",".join(map(str, obs.columns)).encode())
    h.update(json.dumps(sorted([[str(g), str(f), list(ids)] for (g, f), ids in pool.strata.items()])).encode())
    return h.hexdigest()[:16]


def _replicate_rng(seed: int, design: str, size: int, rep: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), _STREAM[design], int(size), int(rep)]))


def analyse_chunk(task: Mapping[str, Any]) -> dict[str, Any]:
    """Analyse replications ``task["reps"]`` of one design and size drawn from the pool.

    Returns ``{"id", "results": [{effect id: p or None}], "failures": [{effect id: reason}],
    "lr": [[effect ids tested by likelihood ratio]]}``, one entry per replication in order
    (plain data: it travels back from a worker).
    """
    pool = _load_pool(task["pool_dir"], task["design"])
    lr: list = []
    results, failures = replicate_effects(pool, task["kind"], task["size"], task["reps"], task["seed"],
                                          task["null_scheme"], separated=task.get("separated", "lr"),
                                          run_effect=bool(task.get("run_effect")), lr_out=lr)
    return {"id": task["id"], "results": results, "failures": failures, "lr": lr}


def replicate_effects(pool: Pool, kind: str, size: int, reps: Sequence[int], seed: int,
                      null_scheme: str | None, *, separated: str = "lr", run_effect: bool = False,
                      lr_out: list | None = None) -> tuple[list[dict], list[dict]]:
    """The p values (None: failed) and failure reasons of replications ``reps`` of one design
    (``kind`` ``"power"`` or ``"null"``) and size, each from its own random stream;
    ``separated`` and ``run_effect`` as in :func:`study_effects`. ``lr_out``, when given, receives per replication
    the effects tested by likelihood ratio."""
    results, failures = [], []
    for rep in reps:
        rng = _replicate_rng(seed, kind, size, rep)
        study = draw_study(pool, size, rng, null_scheme=null_scheme if kind == "null" else None)
        eff = study_effects(study, separated=separated, run_effect=run_effect)
        results.append({k: v["p"] for k, v in eff.items()})
        failures.append({k: v["reason"] for k, v in eff.items() if v["failed"]})
        if lr_out is not None:
            lr_out.append(sorted(k for k, v in eff.items() if v["lr"]))
    return results, failures


def _chunks(kinds: Sequence[str], sizes: Sequence[int], replications: int) -> list[tuple[str, int, list[int]]]:
    out = []
    for kind in kinds:
        for n in sizes:
            for start in range(0, replications, CHUNK):
                out.append((kind, n, list(range(start, min(start + CHUNK, replications)))))
    return out


def _execute(tasks: list[dict], workers: int, client) -> Iterator[dict]:
    """Results of :func:`analyse_chunk` as they finish: serial, local pool or Dask."""
    if client is not None:
        # lazy: Dask is the optional extra "dask"
        from distributed import as_completed as dask_completed

        futures = [client.submit(analyse_chunk, t, pure=False, key=f"sharedsteer-power-{t['id']}-{time.time_ns()}")
                   for t in tasks]
        try:
            for f in dask_completed(futures, loop=client.loop):
                yield f.result()
        finally:
            client.cancel(futures)
        return
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            yield analyse_chunk(t)
        return
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                             mp_context=multiprocessing.get_context(method)) as ex:
        futures = [ex.submit(analyse_chunk, t) for t in tasks]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            for f in futures:
                f.cancel()


# --------------------------------------------------------------------------------------------
# aggregation


def power_summary(chunks: Mapping[str, Mapping[str, Any]], kinds: Sequence[str], sizes: Sequence[int],
                  replications: int, alpha: float) -> dict[str, Any]:
    """Rejection counts, rates and intervals per effect and size from the chunk results.

    Returns ``{"power": [effect rows], "type1": [effect rows], "failures": {...}}`` (see
    ``docs/studies.md`` for the fields).
    """
    out: dict[str, Any] = {}
    for kind in kinds:
        per: dict[str, dict[int, dict[str, Any]]] = {}
        meta: dict[str, dict] = {}
        for key, c in sorted(chunks.items()):
            if c["kind"] != kind:
                continue
            n = c["size"]
            lrs = c.get("lr") or [[] for _ in c["results"]]
            for res, fail, lr in zip(c["results"], c["failures"], lrs):
                lr = set(lr)
                for eff, p in res.items():
                    cell = per.setdefault(eff, {}).setdefault(n, {"rejected": 0, "failed": 0, "tested": 0,
                                                                   "reasons": {}, "lr": 0})
                    cell["tested"] += 1
                    cell["lr"] += eff in lr
                    if p is None:
                        cell["failed"] += 1
                        r = fail.get(eff, "")
                        cell["reasons"][r] = cell["reasons"].get(r, 0) + 1
                    elif p < alpha:
                        cell["rejected"] += 1
                    meta.setdefault(eff, {"model": eff.rsplit(": ", 1)[0]})
        rows = []
        tested_models = {meta[e]["model"] for e in per if not e.endswith(": (model)")}
        for eff, by_size in per.items():
            if kind == "null" and not _about_scheme(eff):
                continue  # the null design leaves the other factors' effects in place
            if eff.endswith(": (model)") and meta[eff]["model"] in tested_models:
                continue  # its tests are listed, with the replications in which it failed
            pts = []
            for n in sizes:
                cell = by_size.get(n, {"rejected": 0, "failed": 0, "tested": 0, "reasons": {}, "lr": 0})
                # a replication in which the effect did not appear (its model failed) is a failure
                failed = cell["failed"] + (replications - cell["tested"])
                lo, hi = clopper_pearson(cell["rejected"], replications)
                pts.append({"size": n, "replications": replications, "rejected": cell["rejected"],
                            "failed": failed, "likelihood_ratio": cell["lr"],
                            "rate": cell["rejected"] / replications, "ci_low": lo, "ci_high": hi,
                            "failure_reasons": dict(sorted(cell["reasons"].items(), key=lambda kv: -kv[1])[:3])})
            row = {"effect": eff, "model": meta[eff]["model"], "kind": _kind_of(eff), "by_size": pts}
            if kind == "power":
                for target in POWER_TARGETS:
                    row[f"smallest_size_{round(target * 100)}"] = next(
                        (p["size"] for p in pts if p["rate"] >= target), None)
            else:
                row["anticonservative"] = any(p["ci_low"] > alpha for p in pts)
            rows.append(row)
        out[kind] = rows
    return out


def _about_scheme(effect: str) -> bool:
    tail = effect.rsplit(": ", 1)[1]
    if tail == "(model)":
        return True
    head = tail.split(" ", 1)[0]
    return "scheme" in head.split(":")


def _kind_of(effect: str) -> str:
    tail = effect.rsplit(": ", 1)[1]
    if tail == "(model)":
        return "model"
    if " vs " in tail:
        return "pairwise"
    if " within " in tail:
        return "simple_effect"
    return "test"


# --------------------------------------------------------------------------------------------
# the analysis


@dataclass(frozen=True)
class PowerResult:
    """What :func:`run_power` wrote.

    Attributes
    ----------
    out_dir : Path
    data : dict
        The content of ``power.json``.
    json, html, figure : Path
    """

    out_dir: Path
    data: dict
    json: Path
    html: Path
    figure: Path

    def headline(self) -> str:
        """A one-line statement: how many effects reach 80 % power at the largest size."""
        rows = self.data["power"]
        top = self.data["sizes"][-1]
        tests = [r for r in rows if r["kind"] == "test" and not r["effect"].endswith((SATTERTHWAITE, RUN_EFFECT))]
        reached = [r for r in tests if r["by_size"][-1]["rate"] >= 0.8]
        unit = self.data["size_unit"]
        best = max(tests, key=lambda r: r["by_size"][-1]["rate"], default=None)
        text = (f"power ({self.data['replications']} replications, alpha {self.data['alpha']:g}): "
                f"{len(reached)} of {len(tests)} model terms reach 80 % with {top} {unit}")
        if best is not None:
            b = best["by_size"][-1]
            text += f"; best: {best['effect']} {b['rate']:.0%} [{b['ci_low']:.0%}, {b['ci_high']:.0%}]"
        return text


def _null_scheme(d: StudyDefinition, null_scheme: str | None) -> str:
    schemes = [c.scheme for c in d.conditions]
    if null_scheme is not None:
        if null_scheme not in schemes:
            raise InputError(f"--null-scheme {null_scheme!r} is not a condition of {d.name}; "
                             f"conditions: {', '.join(schemes)}")
        return null_scheme
    shared = [s for s in schemes if s not in _SHARED_EXCLUDED]
    return (shared or schemes)[0]


def _check_within_null(d: StudyDefinition) -> None:
    shared = [c for c in d.conditions if c.scheme not in _SHARED_EXCLUDED]
    if len(shared) < 2:
        raise InputError(f"study {d.name}: the null design permutes the scheme labels of the shared conditions "
                         f"and needs at least two of them, got {[c.scheme for c in shared]}; give --no-null")


def run_power(definition: StudyDefinition | str | Path, out_dir: str | Path, *, sizes: Sequence[int],
              replications: int = 200, alpha: float = 0.05, seed: int = 0, pool_size: int | None = None,
              workers: int | None = None, scheduler: str | None = None, fresh: bool = False,
              null: bool = True, null_scheme: str | None = None, trial_function: str = DEFAULT_TRIAL_FUNCTION,
              progress: bool = True, scheduler_timeout: float = 10.0, pool_dir: str | Path | None = None,
              separated: str = "lr", run_effect: bool = False) -> PowerResult:
    """Power of every test of a study's analysis at each size; ``power.json``, figure, HTML.

    Parameters
    ----------
    definition
        A :class:`StudyDefinition`, ``ch2``, ``ch3`` or a study TOML path.
    out_dir
        Output directory: ``pool/`` (the simulated pool, a study directory), ``fits/`` (finished
        chunks), ``fresh/`` (with ``fresh``), ``power.json``, ``power.html``, ``figures/``.
    sizes
        Participants per replicated study (per group for a between design).
    replications
        Replicated studies per size (and per size of the null design).
    alpha
        Significance level of every test (adjusted p values for pairwise comparisons).
    seed
        Seed of the pool (the study seed) and of the draws.
    pool_size
        Participants in the pool (per group for a between design); default
        max(:data:`DEFAULT_POOL_SIZE`, largest size).
    workers, scheduler, trial_function, progress, scheduler_timeout
        As for :func:`sharedsteer.studies.runner.run_study`; the fits use the same executor.
    fresh
        Simulate every replicated study from scratch instead of resampling the pool.
    null
        Also run the null design (type-I error calibration).
    null_scheme
        Between design: the group whose pool the null design's two groups are drawn from
        (default: the first condition with automation).

    pool_dir
        An existing study directory of the same study (``study run`` output) to use as the pool
        instead of simulating one; its participants are the pool.
    separated
        ``"lr"`` (default): the tests of a separated GLMM or Poisson fit are likelihood-ratio
        tests (counted per effect and size as ``likelihood_ratio``); ``"fail"``: such a fit is a
        failed fit, as with the spec's Wald tests alone.
    run_effect
        Also give every LMM and hit GLMM term test and simple effect with a random intercept
        per run within each participant (effects suffixed :data:`RUN_EFFECT`; the LMMs with
        Satterthwaite df, the GLMMs with Wald or, when separated, likelihood-ratio tests): the
        correction for the run-level correlation that makes the Chapter 2 scheme tests
        anti-conservative in the null design.

    Returns
    -------
    PowerResult
    """
    d = load_study(definition)
    sizes = parse_sizes(sizes)
    if isinstance(replications, bool) or not isinstance(replications, int) or replications < 1:
        raise InputError(f"--replications must be an integer >= 1, got {replications!r}")
    if not (isinstance(alpha, (int, float)) and 0 < alpha < 1):
        raise InputError(f"--alpha must lie in (0, 1), got {alpha!r}")
    if pool_size is None:
        pool_size = max(DEFAULT_POOL_SIZE, sizes[-1])
    if isinstance(pool_size, bool) or not isinstance(pool_size, int) or pool_size < 2:
        raise InputError(f"--pool-size must be an integer >= 2, got {pool_size!r}")
    nscheme = _null_scheme(d, null_scheme)
    _check_separated(separated)
    if null and d.design == "within":
        _check_within_null(d)
    groups = len(d.conditions) if d.design == "between" else 1
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    kinds = ["power"] + (["null"] if null else [])
    code = model_fingerprint(trial_function)  # the fits' code: a finished chunk of other code is refitted
    exec_kw = dict(workers=workers, scheduler=scheduler, trial_function=trial_function,
                   scheduler_timeout=scheduler_timeout)
    pool_info: dict[str, Any]
    if fresh:
        chunks = _run_fresh(d, out, sizes, replications, seed, kinds, nscheme, groups, progress, exec_kw,
                            separated=separated, run_effect=run_effect)
        pool_info = {"dir": None, "digest": None, "model": None, "participants": None}
    else:
        failed_trials = 0
        if pool_dir is None:
            pool_dir = out / "pool"
            res = run_study(d, pool_dir, participants=pool_size * groups, seed=seed, progress=progress,
                            sessions=None, **exec_kw)
            failed_trials = len(res.failed)
        else:
            pool_dir = Path(pool_dir)
            _check_pool_dir(pool_dir, d)
        pool = _load_pool(str(pool_dir), d.design)
        _load_pool.cache_clear()  # workers read the finished pool themselves
        digest = pool_digest(pool)
        with closing(catalog.connect(pool_dir)) as conn:
            simulated_by = catalog.read_identity(conn).get("model")  # None: a pool of older code
        pool_info = {"dir": str(pool_dir), "digest": digest, "model": simulated_by, "participants": sum(len(v) for v in pool.strata.values()),
                     "per_group": (sum(len(v) for v in pool.strata.values()) // groups) if d.design == "between" else None,
                     "strata": {f"{g or 'all'}/{f or '-'}": len(ids) for (g, f), ids in pool.strata.items()},
                     "excluded_incomplete": list(pool.excluded), "failed_trials": failed_trials}
        chunks = _run_fits(out, str(pool_dir), d.design, sizes, replications, seed, kinds, nscheme,
                           workers, scheduler, scheduler_timeout, progress, separated=separated,
                           run_effect=run_effect, pool=digest, code=code)
    summary = power_summary(chunks, kinds, sizes, replications, alpha)
    data = {
        "study": d.name, "chapter": d.chapter, "design": d.design, "seed": int(seed), "alpha": float(alpha),
        "replications": int(replications), "sizes": list(sizes),
        "size_unit": "participants per group" if d.design == "between" else "participants",
        "method": "fresh" if fresh else "resample", "pool": pool_info, "separated_fits": separated,
        "run_effect": bool(run_effect), "code": code,
        "null_design": None if not null else (
            {"kind": "two groups of one scheme", "scheme": nscheme} if d.design == "between"
            else {"kind": "scheme labels of each participant's shared runs permuted"}),
        "power": summary["power"], "type1": summary.get("null", []),
        "wall_s": time.perf_counter() - started,
        "written": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }
    json_path, html_path, fig_path = write_power_outputs(data, out)
    return PowerResult(out, data, json_path, html_path, fig_path)


def _check_pool_dir(pool_dir: Path, d: StudyDefinition) -> None:
    if not (pool_dir / "study.sqlite").exists():
        raise InputError(f"--pool {pool_dir} is not a study directory (no study.sqlite); give the --out "
                         "directory of `sharedsteer study run`")
    with closing(catalog.connect(pool_dir)) as conn:
        identity = catalog.read_identity(conn)
    if identity.get("study") != d.name:
        raise InputError(f"--pool {pool_dir} holds study {identity.get('study')!r}, not {d.name!r}; give a "
                         f"directory of `sharedsteer study run {d.name}`")


def _run_fits(out: Path, pool_dir: str, design: str, sizes, replications, seed, kinds, nscheme, workers,
              scheduler, scheduler_timeout, progress, *, separated: str = "lr",
              run_effect: bool = False, pool: str = "", code: str = "") -> dict[str, dict]:
    # a finished chunk is reused only when everything it depends on is the same: the draws (seed,
    # null scheme), the tests (separated, run effect), the pool it drew from and the code that fitted it
    fits = out / "fits"
    fits.mkdir(exist_ok=True)
    done: dict[str, dict] = {}
    tasks = []
    for kind, n, reps in _chunks(kinds, sizes, replications):
        cid = f"{kind}-n{n:03d}-r{reps[0]:05d}-{reps[-1]:05d}"
        path = fits / f"{cid}.json"
        if path.exists():
            try:
                c = json.loads(path.read_text())
                if (c.get("seed") == seed and c.get("null_scheme") == nscheme and c.get("separated") == separated
                        and bool(c.get("run_effect")) == bool(run_effect) and c.get("pool") == pool
                        and c.get("code") == code):
                    done[cid] = c
                    continue
            except json.JSONDecodeError:
                pass  # a chunk cut short: recompute it
        tasks.append({"id": cid, "pool_dir": pool_dir, "design": design, "kind": kind, "size": n, "reps": reps,
                      "seed": int(seed), "null_scheme": nscheme, "separated": separated,
                      "run_effect": bool(run_effect)})
    by_id = {t["id"]: t for t in tasks}
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    client = connect_scheduler(scheduler, scheduler_timeout) if scheduler is not None else None
    bar = _progress(sum(len(t["reps"]) for t in tasks), "fits", progress)
    try:
        for res in _execute(tasks, n_workers, client):
            t = by_id[res["id"]]
            c = {"kind": t["kind"], "size": t["size"], "reps": t["reps"], "seed": t["seed"],
                 "null_scheme": t["null_scheme"], "separated": t["separated"], "run_effect": t["run_effect"],
                 "pool": pool, "code": code,
                 "results": res["results"],
                 "failures": res["failures"], "lr": res["lr"]}
            tmp = fits / f"{t['id']}.json.tmp"
            tmp.write_text(json.dumps(c))
            tmp.replace(fits / f"{t['id']}.json")  # a chunk is kept whole or not at all
            done[t["id"]] = c
            bar.update(len(t["reps"]))
    finally:
        bar.close()
        if client is not None:
            client.close()
    return done


def _null_definition(d: StudyDefinition, scheme: str) -> StudyDefinition:
    """The between null design for fresh studies: one group of ``scheme``, split in two later."""
    return dataclasses.replace(d, conditions=(Condition(scheme),), name=f"{d.name}-null",
                               fault_schemes=tuple(s for s in d.fault_schemes if s == scheme))


def _run_fresh(d, out: Path, sizes, replications, seed, kinds, nscheme, groups, progress, exec_kw, *,
               separated: str = "lr", run_effect: bool = False) -> dict:
    """Every replicated study simulated from scratch (the check of the resampling)."""
    chunks: dict[str, dict] = {}
    for kind in kinds:
        for n in sizes:
            results, failures, lrs = [], [], []
            for rep in range(replications):
                rdir = out / "fresh" / f"{kind}-n{n:03d}-r{rep:05d}"
                rseed = derive_seed(seed, _STREAM[kind], n, rep)
                if kind == "null" and d.design == "between":
                    res = run_study(_null_definition(d, nscheme), rdir, participants=2 * n, seed=rseed,
                                    progress=False, **exec_kw)
                else:
                    res = run_study(d, rdir, participants=n * groups, seed=rseed, progress=False, **exec_kw)
                del res
                study = load_study_dir(rdir)
                rng = _replicate_rng(seed, kind, n, rep)
                if kind == "null":
                    study = _fresh_null(study, d.design, nscheme, rng)
                eff = study_effects(study, separated=separated, run_effect=run_effect)
                results.append({k: v["p"] for k, v in eff.items()})
                failures.append({k: v["reason"] for k, v in eff.items() if v["failed"]})
                lrs.append(sorted(k for k, v in eff.items() if v["lr"]))
                if progress and sys.stderr.isatty():
                    print(f"\rfresh {kind} n={n}: {rep + 1}/{replications}", end="", file=sys.stderr)
            chunks[f"{kind}-n{n:03d}"] = {"kind": kind, "size": n, "results": results, "failures": failures,
                                          "lr": lrs}
    if progress and sys.stderr.isatty():
        print(file=sys.stderr)
    return chunks


def _fresh_null(study, design: str, scheme: str, rng):
    """Null design of a fresh study: within, runs' labels permuted; between, the one group split
    into halves A and B within each automation-fault stratum."""
    obs = study.obstacles.copy()
    if design == "within":
        parts = [_permute_runs(rows, rng) for _, rows in obs.groupby("participant", sort=True)]
        # lazy: pandas costs 0.5 s at import (docs/architecture.md)
        import pandas as pd

        rest = obs[obs["participant"].isna()]
        return dataclasses.replace(study, obstacles=pd.concat(parts + [rest], ignore_index=True))
    strata, _ = pool_strata(study, "between")
    label = {}
    for (_g, _f), ids in strata.items():
        order = rng.permutation(len(ids))
        for k, i in enumerate(order):
            label[ids[int(i)]] = f"{scheme}_{'AB'[k % 2]}"
    obs["scheme"] = obs["participant"].map(label).fillna(obs["scheme"])
    survey = study.survey
    if survey is not None:
        survey = survey.assign(scheme=survey["participant"].map(label).fillna(survey["scheme"]))
    return dataclasses.replace(study, obstacles=obs, survey=survey)
