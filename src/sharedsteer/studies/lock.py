"""The exclusive lock of a study directory (``study.lock``, ``docs/studies.md``).

One runner at a time writes a study directory: two runners on the same ``--out`` would run every
trial twice, overwrite each other's logs and record whichever finished last. The runner process
holds an exclusive ``flock`` on ``study.lock`` for as long as it runs trials (serial, local pool
or Dask: the workers never touch the lock or the catalog) and writes who it is into the file
(pid, host, start time, command).

Why ``flock`` and not an ``O_EXCL`` file: the kernel drops the lock when the holding process
dies, even by ``kill -9``, so a crashed runner can never block its study; the file's content
then names the runner that is gone, which is how a stale lock is recognised and reported when
the next runner takes it over. The file is never deleted (deleting a lock file lets two
processes lock two different inodes); a clean release empties it. On a network file system the
lock relies on the file system's lock support (NFSv4 has it; Linux maps ``flock`` onto NFS
byte-range locks); where there is none, acquiring is a one-line error rather than no lock.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from sharedsteer.errors import InputError

LOCK_NAME = "study.lock"


@dataclass(frozen=True)
class LockHolder:
    """Who holds (or held) a study directory: ``pid`` on ``host`` since ``started`` (s since
    the epoch), running ``command``."""

    pid: int
    host: str
    started: float
    command: str = ""

    def describe(self) -> str:
        when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(self.started))
        return f"pid {self.pid} on {self.host}, started {when}"

    def to_json(self) -> str:
        return json.dumps({"pid": self.pid, "host": self.host, "started": self.started, "command": self.command})


class StudyLockedError(InputError):
    """Another runner holds the study directory."""


def _parse_holder(text: str) -> LockHolder | None:
    try:
        d = json.loads(text)
        return LockHolder(pid=int(d["pid"]), host=str(d["host"]), started=float(d["started"]),
                          command=str(d.get("command", "")))
    except (ValueError, KeyError, TypeError):  # empty (released cleanly) or not ours
        return None


def _read_fd(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    chunks = []
    while True:
        b = os.read(fd, 65536)
        if not b:
            break
        chunks.append(b)
    return b"".join(chunks).decode("utf-8", "replace")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _this_holder() -> LockHolder:
    return LockHolder(pid=os.getpid(), host=socket.gethostname(), started=time.time(),
                      command=" ".join([os.path.basename(sys.argv[0] or "python"), *sys.argv[1:]])[:500])


class StudyLock:
    """The exclusive lock on ``study_dir``; :meth:`acquire` once, :meth:`release` at the end.

    Parameters
    ----------
    study_dir
        The study directory (created if absent).
    """

    def __init__(self, study_dir: str | Path):
        self.study_dir = Path(study_dir)
        self.path = self.study_dir / LOCK_NAME
        self._fd: int | None = None
        self.taken_over: LockHolder | None = None

    def acquire(self, *, tries: int = 5, retry_s: float = 0.05) -> "StudyLock":
        """Take the lock or raise :class:`StudyLockedError` naming the holder.

        ``tries``: a lock found busy with no holder written is retried briefly, since
        ``study status`` probes it for an instant (:func:`read_holder`).
        """
        self.study_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(str(self.path), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            for attempt in range(tries):
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    holder = _parse_holder(_read_fd(fd))
                    if holder is not None or attempt == tries - 1:
                        who = holder.describe() if holder else "a process that wrote no holder"
                        raise StudyLockedError(
                            f"{self.study_dir} is in use by another study runner ({who}); wait for it to "
                            f"end or stop it, or use another --out") from None
                    time.sleep(retry_s)
                except OSError as exc:  # ENOLCK: a file system without locks
                    raise InputError(f"cannot lock {self.path} ({exc.strerror or exc}); the study directory must "
                                     f"be on a file system with file locks (local, or NFSv4)") from None
            previous = _parse_holder(_read_fd(fd))
            me = _this_holder()
            if previous is not None and (previous.pid, previous.host) != (me.pid, me.host):
                self.taken_over = previous
            os.ftruncate(fd, 0)
            os.pwrite(fd, (me.to_json() + "\n").encode(), 0)
            os.fsync(fd)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def stale_message(self) -> str | None:
        """The one-line message about a stale lock taken over by :meth:`acquire`, if any."""
        h = self.taken_over
        if h is None:
            return None
        why = ("that process is gone" if h.host != socket.gethostname() or not _pid_alive(h.pid)
               else "that pid now belongs to another process")
        return (f"{self.study_dir}: taking over the stale lock of a runner that ended without releasing it "
                f"({h.describe()}; {why}); its unfinished trials run again")

    def release(self) -> None:
        """Empty the lock file (a clean end) and unlock it."""
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)
        except OSError:  # a full or read-only disk: the kernel still drops the lock below
            pass
        finally:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def read_holder(study_dir: str | Path) -> LockHolder | None:
    """The runner holding ``study_dir`` now, or None when no runner holds it.

    Probes the lock for an instant with a shared, non-blocking ``flock``: if that succeeds,
    nobody holds the exclusive lock (whatever the file says).
    """
    path = Path(study_dir) / LOCK_NAME
    try:
        fd = os.open(str(path), os.O_RDONLY | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _parse_holder(_read_fd(fd)) or LockHolder(pid=0, host="?", started=0.0)
        except OSError as exc:
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP):
                return None
            raise
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


_held: dict[str, list] = {}  # resolved directory -> [StudyLock, depth] held by this process
_held_guard = threading.Lock()


@contextmanager
def study_lock(study_dir: str | Path, *, log: Callable[[str], None] | None = None) -> Iterator[StudyLock]:
    """``with study_lock(dir):`` hold the directory's lock; re-entrant within one process (a
    study's summary is written under the same lock as its trials).

    ``log`` receives the stale-lock message (default: stderr).
    """
    key = os.path.realpath(study_dir)
    with _held_guard:
        entry = _held.get(key)
        if entry is not None:
            entry[1] += 1
    if entry is None:
        lock = StudyLock(study_dir).acquire()
        msg = lock.stale_message()
        if msg:
            (log or (lambda m: print(f"sharedsteer: {m}", file=sys.stderr)))(msg)
        entry = [lock, 1]
        with _held_guard:
            _held[key] = entry
    try:
        yield entry[0]
    finally:
        with _held_guard:
            entry[1] -= 1
            last = entry[1] == 0
            if last:
                _held.pop(key, None)
        if last:
            entry[0].release()
