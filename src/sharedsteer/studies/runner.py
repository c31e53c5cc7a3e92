"""The study runner: execute the trials of a study serially, in a local process pool or on a
Dask distributed cluster, with identical results for the same seed (``docs/studies.md``).

Why the results do not depend on the executor: every trial carries its own seed (drawn by
:func:`sharedsteer.studies.protocol.expand` from the study seed), no random state is shared
between trials, and results are recorded and reported sorted by run id, never in completion
order.

The parent process is the only writer of the catalog (``study.sqlite``). Workers run
:func:`execute_trial`, which imports the trial function by dotted path, calls it and returns
plain data: a failure inside a trial comes back as a record, never as an exception that would
stop the study. A rerun into the same directory skips the trials marked completed whose log
still matches the fingerprint recorded in the catalog, so an interrupted or partly failed study
is resumed by running it again.

What a crash can lose (``docs/reliability.md``): at most the trials in progress. The runner holds
the directory's lock (:mod:`sharedsteer.studies.lock`), pool workers die with it, every log is
written atomically and verified before it is trusted (:mod:`sharedsteer.studies.logcheck`), and
an I/O error (a full disk) stops the study with one line, its unfinished trials left pending.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import importlib
import importlib.util
import json
import math
import multiprocessing
import os
import signal
import sqlite3
import sys
import threading
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing, contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from sharedsteer import __version__ as PACKAGE_VERSION
from sharedsteer.errors import InputError
from sharedsteer.sim.log import TEMP_SUFFIX
from sharedsteer.studies import catalog, logcheck
from sharedsteer.studies.catalog import OBSTACLE_METRICS
from sharedsteer.studies.lock import study_lock
from sharedsteer.studies.protocol import (
    AUTOMATION_BEHAVIORS,
    StudyDefinition,
    Trial,
    expand,
    load_study,
    participant_rows,
)
from sharedsteer.studies import DEFAULT_TRIAL_FUNCTION
from sharedsteer.studies.summary import write_summary

RUN_STATUSES = ("terminated", "truncated")
FAULTS = ("none", "human", "automation")


class StudyIOError(OSError):
    """An I/O error (a full disk, a lost or read-only file system) stopped the study.

    The message is one line; the trials not recorded are left ``pending``, so rerunning the
    same command resumes once the cause is fixed. ``errno`` is the underlying error's.
    """

    def __init__(self, message: str, errno_: int | None = None):
        super().__init__(message)
        self.errno = errno_


@dataclass(frozen=True)
class StudyResult:
    """What a call of :func:`run_study` (or :func:`run_trials`) did.

    Attributes
    ----------
    study_dir : Path
    summary : dict
        The content of ``summary.json`` (empty for a sweep, which writes ``sweep.csv``).
    planned : int
        Trials in the plan.
    completed, failed, skipped : tuple of str
        Run ids completed or failed by this call, and those skipped as already completed;
        each sorted.
    results : tuple of dict
        The trial function's results of this call, sorted by run id.
    """

    study_dir: Path
    summary: dict
    planned: int
    completed: tuple[str, ...]
    failed: tuple[str, ...]
    skipped: tuple[str, ...]
    results: tuple[dict, ...]

    @property
    def success(self) -> bool:
        return not self.failed


# --------------------------------------------------------------------------------------------
# the worker side


@lru_cache(maxsize=None)
def resolve_trial_function(path: str) -> Callable[[dict, str], dict]:
    """Import ``"package.module:function"``; raise :class:`InputError` naming what is wrong."""
    if not isinstance(path, str) or path.count(":") != 1 or not all(path.split(":")):
        raise InputError(f"trial_function must be 'package.module:function', got {path!r}")
    module_name, func_name = path.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise InputError(f"trial_function {path!r}: cannot import {module_name} ({exc})") from None
    func = getattr(module, func_name, None)
    if not callable(func):
        raise InputError(f"trial_function {path!r}: {module_name} has no function {func_name!r}")
    return func


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _io_line(exc: OSError) -> str:
    """``No space left on device: logs/P01-T03.parquet`` (strerror and file, one line)."""
    what = exc.strerror or _one_line(exc)
    return f"{what}: {exc.filename}" if exc.filename else what


def execute_trial(trial_function: str, trial: dict, out_dir: str, driver_state: Any = None) -> dict:
    """Run one trial in a worker and return plain, picklable data.

    ``driver_state`` (a session's carried participant state) is passed to the trial function as
    a keyword only when it is not None, so trial functions without that keyword work too.

    Returns
    -------
    dict
        ``{"run_id", "ok", "result" (the trial function's dict, when ok, without its
        ``driver_state``), "driver_state", "error" (one line), "traceback", "started",
        "finished" (s since the epoch)}``.
    """
    started = time.time()
    try:
        fn = resolve_trial_function(trial_function)
        kwargs = {} if driver_state is None else {"driver_state": driver_state}
        result = fn(dict(trial), str(out_dir), **kwargs)
        state = result.pop("driver_state", None) if isinstance(result, dict) else None
        return {"run_id": trial["run_id"], "ok": True, "result": result, "driver_state": state, "error": None,
                "traceback": None, "started": started, "finished": time.time()}
    except OSError as exc:  # a full disk or a lost file system: the study stops (run_trials)
        return {"run_id": trial["run_id"], "ok": False, "result": None, "driver_state": None,
                "error": _io_line(exc), "traceback": traceback.format_exc(), "started": started,
                "finished": time.time(), "io_error": True, "errno": exc.errno}
    except Exception as exc:  # a failed run is data for the catalog, not the end of the study
        return {"run_id": trial["run_id"], "ok": False, "result": None, "driver_state": None,
                "error": _one_line(exc), "traceback": traceback.format_exc(), "started": started,
                "finished": time.time()}


def execute_unit(trial_function: str, trials: list[dict], out_dir: str) -> list[dict]:
    """Run a unit of work: one trial, or a participant's session in order.

    In a session the ``driver_state`` a trial returns is handed to the participant's next trial
    (trust and expectancy carried between trials, as a person carries them). The state stays
    in the worker; only the records travel. When a trial fails, the rest of the session is not
    run (it would start from another state than in a complete session) and is recorded failed,
    so a rerun redoes the session from its start.
    """
    return list(iter_unit(trial_function, trials, out_dir))


def iter_unit(trial_function: str, trials: list[dict], out_dir: str) -> Iterator[dict]:
    """:func:`execute_unit` record by record (the serial executor records each as it ends)."""
    state = None
    for i, trial in enumerate(trials):
        rec = execute_trial(trial_function, trial, out_dir, state)
        state = rec.pop("driver_state", None)
        yield rec
        if rec.get("io_error"):  # the study stops; the rest of the session stays pending
            return
        if not rec["ok"]:
            now = time.time()
            for t in trials[i + 1:]:
                yield {"run_id": t["run_id"], "ok": False, "result": None,
                       "error": f"not run: {trial['run_id']} of the same session failed",
                       "traceback": "", "started": None, "finished": now}
            return


def _number_or_none(name: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"obstacle metric {name} must be a number or None, got {value!r}")
    return float(value) if math.isfinite(value) else None


def check_result(trial: Mapping[str, Any], result: Any, study_dir: str | Path) -> dict:
    """Validate a trial function's result against the contract; return it normalised.

    Raises
    ------
    ValueError
        Naming the key that breaks the contract (the runner records the trial as failed).
    """
    if not isinstance(result, Mapping):
        raise ValueError(f"the trial function returned {type(result).__name__}, expected a dict")
    for key in ("run_id", "log", "status", "obstacles"):
        if key not in result:
            raise ValueError(f"the trial result has no {key!r}; it has: {', '.join(map(str, result))}")
    if result["run_id"] != trial["run_id"]:
        raise ValueError(f"the trial result is for run {result['run_id']!r}, expected {trial['run_id']!r}")
    if result["status"] not in RUN_STATUSES:
        raise ValueError(f"the trial result status is {result['status']!r}, expected one of {', '.join(RUN_STATUSES)}")
    log = str(result["log"])
    if Path(log).is_absolute():
        raise ValueError(f"the trial result log {log!r} must be relative to the study directory")
    if not (Path(study_dir) / log).exists():
        raise ValueError(f"the trial result log {log!r} does not exist in {study_dir} (on a cluster, the study "
                         f"directory must be shared with every worker under the same path)")
    rows = []
    for i, row in enumerate(result["obstacles"] or []):
        if not isinstance(row, Mapping) or "obstacle_index" not in row or "hit" not in row:
            raise ValueError(f"obstacle row {i} needs 'obstacle_index' and 'hit', got {row!r}")
        if row["hit"] not in (0, 1, True, False):
            raise ValueError(f"obstacle row {i}: hit must be 0 or 1, got {row['hit']!r}")
        if row.get("fault") is not None and row["fault"] not in FAULTS:
            raise ValueError(f"obstacle row {i}: fault must be one of {', '.join(FAULTS)}, got {row['fault']!r}")
        if row.get("automation_behavior") is not None and row["automation_behavior"] not in AUTOMATION_BEHAVIORS:
            raise ValueError(f"obstacle row {i}: automation_behavior must be one of "
                             f"{', '.join(AUTOMATION_BEHAVIORS)}, got {row['automation_behavior']!r}")
        clean = dict(row, obstacle_index=int(row["obstacle_index"]), hit=int(bool(row["hit"])))
        for m in OBSTACLE_METRICS:
            clean[m] = _number_or_none(m, row.get(m))
        rows.append(clean)
    drawn = result.get("participant_parameters")
    if drawn is not None:
        if not isinstance(drawn, Mapping):
            raise ValueError(f"participant_parameters must be a dict, got {type(drawn).__name__}")
        try:
            drawn = json.loads(json.dumps(dict(drawn), allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"participant_parameters must be JSON-serialisable numbers and text ({exc})") from None
    survey = result.get("survey") or {}
    for item, value in survey.items():
        if not isinstance(value, str) and (isinstance(value, bool) or value not in (1, 2, 3, 4, 5)):
            raise ValueError(f"survey item {item!r}: rating must be 1..5 (or free text), got {value!r}")
    return dict(result, log=log, obstacles=rows, survey=survey or None, participant_parameters=drawn)


# --------------------------------------------------------------------------------------------
# executors: each yields execute_trial records as the trials finish


def _serial(units: Sequence[list[dict]], trial_function: str, out_dir: str) -> Iterator[dict]:
    for unit in units:
        yield from iter_unit(trial_function, unit, out_dir)


def _lost(unit: list[dict], exc: BaseException, where: str) -> list[dict]:
    now = time.time()
    return [{"run_id": t["run_id"], "ok": False, "result": None, "error": f"{where}: {_one_line(exc)}",
             "traceback": "".join(traceback.format_exception(exc)), "started": None, "finished": now}
            for t in unit]


PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_PERIOD_S = 0.2
"""How often a pool worker checks that its runner is alive (s; chosen: a worker outlives a
killed runner by at most this long where the death signal is not available)."""


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (a killed runner its parent has not
    reaped yet is dead for this purpose)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            # the state follows the parenthesised command name, which may itself hold spaces
            return f.read().rsplit(b")", 1)[1].split()[0] not in (b"Z", b"X")
    except (OSError, IndexError):
        return True  # no /proc: trust kill(0)


def _set_parent_death_signal() -> bool:
    """Linux: have the kernel SIGKILL this process when its parent dies (``prctl``)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_runner(runner_pid: int, parent_pid: int, period_s: float) -> None:
    while True:
        time.sleep(period_s)
        if os.getppid() != parent_pid or not process_alive(runner_pid):
            os._exit(70)  # at once: no cleanup, no further write (a log in progress is a temp file)


def worker_init(runner_pid: int) -> None:
    """Pool worker initializer: the worker dies with its runner.

    Two mechanisms, because neither covers every case alone. A watchdog thread checks every
    ``WATCHDOG_PERIOD_S`` that the runner is alive (not a zombie) and the worker's parent
    unchanged, and ends the worker with ``os._exit`` otherwise; this is what stops a worker of
    the forkserver, whose parent is the forkserver, which stays alive as long as any worker
    holds its pipe. On Linux the kernel also kills the worker when its parent dies
    (``PR_SET_PDEATHSIG``): immediate where the parent is the runner (the spawn start method).
    Without this, a worker of a killed runner would finish its unit (a whole session) unseen,
    writing logs into a directory a new runner may already own.
    """
    parent = os.getppid()
    _set_parent_death_signal()
    if not process_alive(runner_pid) or os.getppid() != parent:  # died before the signal was set
        os._exit(70)
    threading.Thread(target=_watch_runner, args=(runner_pid, parent, WATCHDOG_PERIOD_S), daemon=True,
                     name="sharedsteer-runner-watchdog").start()


def _pool(units: Sequence[list[dict]], trial_function: str, out_dir: str, workers: int) -> Iterator[dict]:
    # forkserver (or spawn): a clean interpreter per worker, never a fork of a parent that may hold
    # numba/LLVM threads, an open SQLite handle, the study lock or a Dask client.
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method),
                             initializer=worker_init, initargs=(os.getpid(),))
    futures = {}
    finished = False
    try:
        futures = {ex.submit(execute_unit, trial_function, u, out_dir): u for u in units}
        for f in as_completed(futures):
            try:
                records = f.result()
            except Exception as exc:  # a worker died (BrokenProcessPool) or the records did not pickle
                records = _lost(futures[f], exc, "worker process failed")
            yield from records
        finished = True
    finally:
        if not finished:
            # interrupted: a worker would otherwise finish its unit (a whole session) unseen and
            # orphaned; Ctrl-C reaches the workers itself, a SIGTERM to the parent does not.
            # ProcessPoolExecutor has no public way to stop running tasks before Python 3.14.
            procs = list(getattr(ex, "_processes", {}).values())
            for proc in procs:
                proc.terminate()
            for proc in procs:  # gone before the runner cleans up or releases the lock
                proc.join(timeout=5.0)
        ex.shutdown(wait=False, cancel_futures=True)


def connect_scheduler(address: str, timeout: float = 10.0):
    """A ``distributed.Client`` on the scheduler at ``address``; InputError when unreachable."""
    try:
        # lazy: Dask is the optional extra "dask"
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed; install sharedsteer[dask]") from None
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s "
                         f"({_one_line(exc)}); start one with `dask scheduler` and workers with "
                         f"`dask worker ADDRESS`, or check the address") from None


def _dask(units: Sequence[list[dict]], trial_function: str, out_dir: str, client) -> Iterator[dict]:
    # lazy: Dask is the optional extra "dask"
    from distributed import as_completed as dask_completed

    futures = []
    try:
        # pure=False: a trial is an action with a side effect (its log), never a cached value
        futures = [client.submit(execute_unit, trial_function, u, out_dir, pure=False,
                                 key=f"sharedsteer-{u[0]['run_id']}-{os.getpid()}-{time.time_ns()}")
                   for u in units]
        by_key = {f.key: u for f, u in zip(futures, units)}
        for f in dask_completed(futures, loop=client.loop):
            try:
                records = f.result()
            except Exception as exc:  # a worker was lost, or the task could not be deserialised
                records = _lost(by_key[f.key], exc, "Dask task failed")
            yield from records
    finally:
        if futures:
            client.cancel(futures)


@contextmanager
def _sigterm_as_interrupt():
    """Within a study, SIGTERM (``kill``, a batch system's stop) unwinds like Ctrl-C, so the
    catalog is left consistent; the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _check_executor(workers: int | None, scheduler: str | None) -> int:
    if scheduler is not None and workers is not None:
        raise InputError("give either workers (a local process pool) or scheduler (a Dask cluster), not both")
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be an integer >= 1 (1 runs serially), got {workers!r}")
    return workers


def _progress(total: int, desc: str, enabled: bool):
    # lazy: tqdm costs 0.2 s at import; only a progress bar needs it
    from tqdm import tqdm

    show = enabled and total > 0 and sys.stderr.isatty()  # no bar in logs, pipes or CI
    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=not show, dynamic_ncols=True)


def work_units(trials: Sequence[dict], sessions: bool) -> list[list[dict]]:
    """Group trial dicts into units of work: one per trial, or one per participant's session
    (in session order; trials without a participant stay alone), sorted by first run id."""
    if not sessions:
        return [[t] for t in sorted(trials, key=lambda t: t["run_id"])]
    by_participant: dict[str, list[dict]] = {}
    units = []
    for t in trials:
        if t.get("participant") is None:
            units.append([t])
        else:
            by_participant.setdefault(t["participant"], []).append(t)
    units += [sorted(u, key=lambda t: t["trial_index"]) for u in by_participant.values()]
    return sorted(units, key=lambda u: u[0]["run_id"])


def run_trials(trials: Sequence[Trial], out_dir: str | Path, *, identity: Mapping[str, Any],
               workers: int | None = None, scheduler: str | None = None,
               trial_function: str = DEFAULT_TRIAL_FUNCTION, progress: bool = True,
               scheduler_timeout: float = 10.0, desc: str = "trials", sessions: bool = False,
               summarize: Callable[[Path], dict] | None = None) -> StudyResult:
    """Execute ``trials`` into the study directory ``out_dir`` through its catalog.

    The engine under :func:`run_study` and :func:`sharedsteer.studies.sweep.run_sweep`; see
    :func:`run_study` for the parameters. ``identity`` is what the directory must hold for a
    rerun to resume it. With ``sessions``, each participant's trials run in order in one worker
    with the participant's state carried (:func:`execute_unit`); a rerun skips a session only
    when all of its trials are completed. ``summarize(out_dir)`` runs under the directory's
    lock after the trials and its dict becomes ``summary`` (empty without it).

    Raises
    ------
    StudyLockedError
        Another runner holds the directory (the message names it).
    StudyIOError
        An I/O error stopped the study; its unfinished trials are pending.
    """
    n_workers = _check_executor(workers, scheduler)
    resolve_trial_function(trial_function)  # a bad path is one error here, not one per trial
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    # connect before touching the directory: an unreachable cluster leaves nothing behind
    client = connect_scheduler(scheduler, scheduler_timeout) if scheduler is not None else None
    try:
        with study_lock(out), _sigterm_as_interrupt():
            res = _run_trials(trials, out, identity, n_workers, client, trial_function, progress, desc,
                              sessions)
            if summarize is not None:
                res = dataclasses.replace(res, summary=summarize(out))
            return res
    except StudyIOError:
        raise
    except (OSError, sqlite3.Error) as exc:  # the catalog, the lock or a summary could not be written
        raise _study_io_error(exc, out, None) from None
    finally:
        if client is not None:
            client.close()


def _study_io_error(exc: BaseException | str, out: Path, run_id: str | None, left: int | None = None,
                    code: int | None = None) -> StudyIOError:
    if isinstance(exc, str):  # a worker's one line (execute_trial)
        what = exc
    elif isinstance(exc, OSError):
        what, code = _io_line(exc), exc.errno
    else:  # sqlite3: "database or disk is full", "disk I/O error"
        what = f"the catalog {catalog.catalog_path(out)}: {_one_line(exc)}"
    where = f" in trial {run_id}" if run_id else ""
    pending = f"; {left} unfinished trials are pending" if left else "; unfinished trials are pending"
    return StudyIOError(f"study {out} stopped by an I/O error{where}: {what}{pending}; free space or fix "
                        f"the file system, then rerun the same command to resume", code)


def _remove_stale_temporaries(out: Path) -> None:
    """Temporary files of a killed writer (``logs/.<name>.<pid>-<id>.tmp``, and beside the
    summaries): never a result."""
    for tmp in [*(out / "logs").glob(f".*{TEMP_SUFFIX}"), *out.glob(f".*{TEMP_SUFFIX}")]:
        try:
            tmp.unlink()
        except OSError:  # gone already, or not ours to remove: never a reason to stop
            pass


def _run_trials(trials, out: Path, identity, n_workers: int, client, trial_function: str, progress: bool,
                desc: str, sessions: bool) -> StudyResult:
    (out / "logs").mkdir(parents=True, exist_ok=True)
    specs = [t.to_dict() for t in sorted(trials, key=lambda t: t.run_id)]
    by_id = {t["run_id"]: t for t in specs}
    if len(by_id) != len(specs):
        raise InputError("the plan has duplicate run ids; every trial needs its own run_id")
    with closing(catalog.connect(out, create=True)) as conn:
        catalog.check_or_write_identity(conn, {**identity, "model": model_fingerprint(trial_function)}, out)
        catalog.add_plan(conn, specs, participant_rows(list(trials)))
        catalog.reset_interrupted(conn)
        _remove_stale_temporaries(out)
        done, bad = catalog.verify_completed(conn, out)
        if bad:  # a log that is not what was recorded is run again, never counted completed
            catalog.invalidate(conn, bad)
            first = min(bad)
            print(f"sharedsteer: {len(bad)} completed trial(s) of {out} have a bad log and run again "
                  f"(first: {first}: {bad[first]})", file=sys.stderr)
        # a session reruns from its start unless all of it is done: its state chain must be whole
        units = [u for u in work_units(specs, sessions) if not all(t["run_id"] in done for t in u)]
        todo = [t for u in units for t in u]
        skipped = sorted(set(by_id) - {t["run_id"] for t in todo})
        if client is not None:
            records = _dask(units, trial_function, str(out), client)
        elif n_workers == 1 or len(units) <= 1:
            records = _serial(units, trial_function, str(out))
        else:
            records = _pool(units, trial_function, str(out), min(n_workers, len(units)))
        completed, failed, results = [], [], []
        pending = {t["run_id"] for t in todo}
        catalog.mark_running(conn, sorted(pending))
        bar = _progress(len(todo), desc, progress)
        try:
            for rec in records:
                run_id = rec["run_id"]
                trial = by_id[run_id]
                if rec.get("io_error"):  # every later trial would meet the same full disk
                    raise _study_io_error(rec["error"], out, run_id, len(pending), rec.get("errno"))
                fingerprint = None
                if rec["ok"]:
                    try:
                        result = check_result(trial, rec["result"], out)
                        fingerprint = logcheck.fingerprint(out, result["log"], trial)
                    except ValueError as exc:  # logcheck.BadLog is a ValueError too
                        rec = dict(rec, ok=False, error=f"invalid trial result: {exc}",
                                   traceback=f"the trial function returned {rec['result']!r}")
                if rec["ok"]:
                    catalog.record_completed(conn, trial, result, started=rec["started"], finished=rec["finished"],
                                             fingerprint=fingerprint)
                    completed.append(run_id)
                    results.append(result)
                else:
                    catalog.record_failed(conn, run_id, rec["error"], rec["traceback"] or "",
                                          started=rec["started"], finished=rec["finished"])
                    failed.append(run_id)
                pending.discard(run_id)
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=len(failed))
        except StudyIOError:
            raise
        except (OSError, sqlite3.Error) as exc:  # in this process: the catalog, reading a log
            raise _study_io_error(exc, out, None, len(pending)) from None
        finally:
            # Ctrl-C, an I/O error or an executor error: what was not recorded goes back to
            # pending, so the catalog never claims a trial is running when nothing runs it.
            if hasattr(records, "close"):
                records.close()  # first: stop the workers, so none writes after this
            if client is None and pending:
                _remove_stale_temporaries(out)  # what a stopped local worker was writing
            if pending:
                try:
                    catalog.mark_pending(conn, sorted(pending))
                except (sqlite3.Error, OSError):
                    # the catalog cannot be written either (a full disk): the next run puts
                    # 'running' trials back to pending, and `study status` counts them pending
                    # as soon as no runner holds the lock
                    pass
            bar.close()
    return StudyResult(study_dir=out, summary={}, planned=len(specs), completed=tuple(sorted(completed)),
                       failed=tuple(sorted(failed)), skipped=tuple(skipped),
                       results=tuple(sorted(results, key=lambda r: r["run_id"])))


#: The package's own tree: its code and its data files (tracks, scenarios, published values).
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]
_FINGERPRINTED = (".py", ".toml", ".json", ".csv", ".tir", ".dbc")


def tree_digest(root: str | Path, suffixes: Sequence[str] = _FINGERPRINTED) -> str:
    """SHA-256 (hex) of every file under ``root`` with one of ``suffixes``, by relative path.

    Compiled caches (``__pycache__``) and hidden files are left out, so the digest changes when
    and only when code or data a trial can read changes.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "a.py").write_text("x = 1")
    >>> before = tree_digest(d)
    >>> _ = (d / "a.py").write_text("x = 2")
    >>> tree_digest(d) == before
    False
    """
    root = Path(root)
    h = hashlib.sha256()
    for rel in sorted(f.relative_to(root) for f in root.rglob("*") if f.is_file() and f.suffix in suffixes):
        if "__pycache__" in rel.parts or any(part.startswith(".") for part in rel.parts):
            continue
        name, data = rel.as_posix().encode(), (root / rel).read_bytes()
        h.update(len(name).to_bytes(8, "little") + name + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


@lru_cache(maxsize=None)
def model_fingerprint(trial_function: str = DEFAULT_TRIAL_FUNCTION) -> str:
    """What produced a study's trials: the package version and a digest of its code and data,
    plus the trial function's own file when it lies outside the package (16 hex digits each).

    Stored in a study directory's identity (:func:`run_trials`): a directory whose completed
    trials came from other code or data (another version, a changed default parameter) is never
    resumed with this code, because its results would mix two models.

    Parameters
    ----------
    trial_function : str
        ``"package.module:function"`` of the trials.

    Returns
    -------
    str
        ``"<version>+<package digest>[+<trial module digest>]"``.
    """
    parts = [PACKAGE_VERSION, tree_digest(_PACKAGE_ROOT)[:16]]
    module = trial_function.partition(":")[0]
    spec = importlib.util.find_spec(module)
    origin = Path(spec.origin).resolve() if spec is not None and spec.origin else None
    if origin is not None and origin.is_file() and _PACKAGE_ROOT not in origin.parents:
        parts.append(hashlib.sha256(origin.read_bytes()).hexdigest()[:16])
    return "+".join(parts)


def study_identity(definition: StudyDefinition, participants: int, seed: int, sessions: bool) -> dict[str, Any]:
    """What a study directory is the run of: study, chapter, seed, participants, definition and
    whether participant state is carried (it changes the results)."""
    d = definition.to_dict()
    for k in ("source", "include_training"):  # where it was read from, and a per-run option
        d.pop(k, None)
    return {"kind": "study", "study": definition.name, "chapter": definition.chapter, "seed": int(seed),
            "participants": int(participants), "sessions": bool(sessions), "definition": d}


def run_study(definition: StudyDefinition | str | Path, out_dir: str | Path, *, participants: int | None = None,
              seed: int = 0, workers: int | None = None, scheduler: str | None = None,
              trial_function: str = DEFAULT_TRIAL_FUNCTION, progress: bool = True,
              include_training: bool = False, scheduler_timeout: float = 10.0,
              sessions: bool | None = None) -> StudyResult:
    """Run a study into a directory of logs, catalog and summary; resume it when rerun.

    Parameters
    ----------
    definition
        A :class:`StudyDefinition`, a built-in name (``ch2``, ``ch3``) or a study TOML path.
    out_dir
        The study directory: ``study.sqlite``, ``logs/<run_id>.parquet``, ``summary.json``,
        ``obstacles.csv``, ``runs.csv``. Must be on a file system every worker sees.
    participants
        Number of participants (the definition's when None).
    seed
        Study seed; the same seed gives the same trials and results on every executor.
    workers
        1: serial in this process; N: a local pool of N processes; None: one per core (unless
        ``scheduler`` is given).
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:8786``): run on its workers.
    trial_function
        ``"package.module:function"`` taking ``(trial: dict, out_dir: str)`` and returning the
        trial result (``docs/studies.md``); imported in each worker.
    progress
        Show a progress bar on stderr (only when it is a terminal).
    include_training
        Also run the training trials (Chapter 3 has two per participant).
    scheduler_timeout
        Seconds to wait for the scheduler before giving up.
    sessions
        Run each participant's trials in order in one worker, handing the ``driver_state`` a
        trial returns to the participant's next trial; None: the definition's
        ``[session] carry_state``. Results stay identical on every executor either way.

    Returns
    -------
    StudyResult
    """
    d = load_study(definition)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    trials = expand(d, participants, seed, include_training=include_training or d.include_training)
    n = d.participants if participants is None else participants
    carry = d.carry_state if sessions is None else bool(sessions)
    return run_trials(trials, out_dir, identity=study_identity(d, n, seed, carry), workers=workers,
                      scheduler=scheduler, trial_function=trial_function, progress=progress,
                      scheduler_timeout=scheduler_timeout, desc=d.name, sessions=carry, summarize=write_summary)
