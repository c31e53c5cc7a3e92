"""Reading, recovering and summarising run logs."""

from __future__ import annotations

import json
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sharedsteer.errors import InputError

METADATA_KEY = b"sharedsteer"


@dataclass(frozen=True)
class RunLog:
    """A run log: ``data`` (pandas DataFrame, one row per sample) and ``metadata`` (dict)."""

    data: Any
    metadata: dict

    def channel(self, name: str) -> np.ndarray:
        if name not in self.data.columns:
            raise InputError(f"the log has no channel {name!r}; channels: {', '.join(self.data.columns)}")
        return self.data[name].to_numpy()


def read_log(path: str | Path) -> RunLog:
    """Read a ``.parquet`` run log (or recover a ``.partial`` one in memory)."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"log file {p} does not exist")
    if p.name.endswith(".partial"):
        table = _read_partial(p)
    else:
        try:
            table = pq.read_table(p)
        except (pa.ArrowInvalid, OSError) as exc:
            raise InputError(f"{p} is not a readable Parquet run log ({str(exc).splitlines()[0]}); "
                             f"if the run crashed, read {p.name}.partial instead") from None
    metadata = _metadata(table, p)
    if "time" not in table.column_names or not pa.types.is_floating(table.schema.field("time").type):
        raise InputError(f"{p} has no float 'time' column (s); a sharedsteer run log has one (docs/log-format.md)")
    return RunLog(data=table.to_pandas(), metadata=metadata)


def _metadata(table: pa.Table, p: Path) -> dict:
    """The run metadata of a log: a JSON object under the ``sharedsteer`` key (log-format.md)."""
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise InputError(f"{p} has no sharedsteer metadata; it was not written by sharedsteer")
    try:
        metadata = json.loads(raw)
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{p}: the sharedsteer metadata is not JSON ({str(exc).splitlines()[0]}); "
                         f"the file is damaged or was not written by sharedsteer") from None
    if not isinstance(metadata, dict):
        raise InputError(f"{p}: the sharedsteer metadata must be a JSON object, got {type(metadata).__name__}; "
                         f"the file is damaged or was not written by sharedsteer")
    return metadata


def _read_partial(p: Path) -> pa.Table:
    batches = []
    schema = None
    try:
        with pa.OSFile(str(p), "rb") as f:
            reader = pa.ipc.open_stream(f)
            schema = reader.schema
            while True:
                try:
                    batches.append(reader.read_next_batch())
                except StopIteration:
                    break
                except pa.ArrowInvalid:  # a batch cut by the crash: keep what is complete
                    break
    except pa.ArrowInvalid as exc:
        raise InputError(f"{p} holds no complete data ({exc})") from None
    return pa.Table.from_batches(batches, schema=schema)


def recover(partial: str | Path, out: str | Path | None = None, *, extra_metadata: dict | None = None) -> Path:
    """Write the complete batches of a ``.partial`` recording as a Parquet log; return its path."""
    p = Path(partial)
    if not p.exists():
        raise InputError(f"partial log {p} does not exist")
    table = _read_partial(p)
    md = _metadata(table, p) if (table.schema.metadata or {}).get(METADATA_KEY) is not None else {}
    md.update(extra_metadata or {"status": "recovered"})
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(md, default=str).encode()})
    out = Path(out) if out else p.with_name(p.name[: -len(".partial")])
    write_table_atomic(table, out)
    return out


TEMP_SUFFIX = ".tmp"


def temp_path(path: str | Path) -> Path:
    """A fresh temporary name beside ``path`` (same directory, so the rename is atomic):
    ``.<name>.<pid>-<random>.tmp``, hidden and never matching ``*.parquet``."""
    p = Path(path)
    return p.with_name(f".{p.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}{TEMP_SUFFIX}")


def fsync_directory(directory: str | Path) -> None:
    """Make a rename in ``directory`` durable (where the OS allows opening a directory)."""
    try:
        fd = os.open(str(directory), os.O_RDONLY)
    except OSError:  # not supported on this platform or file system: the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_table_atomic(table: pa.Table, path: str | Path, *, compression: str = "zstd") -> Path:
    """Write ``table`` as the Parquet file ``path`` so that ``path`` is either absent, the old
    file, or the whole new file, never a part of it.

    The table goes to a temporary file in the same directory, which is fsync'ed and renamed
    over ``path`` (``os.replace``, atomic on POSIX); the directory is fsync'ed after. On any
    error (a full disk: ``OSError`` with ``errno.ENOSPC``) the temporary file is removed and the
    error propagates; ``path`` is untouched.
    """
    out = Path(path)
    tmp = temp_path(out)
    try:
        pq.write_table(table, tmp, compression=compression)
        fd = os.open(str(tmp), os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, out)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    fsync_directory(out.parent)
    return out


def summarize(log: RunLog) -> dict[str, Any]:
    """A short summary: duration, samples, rate, channels, and a few vehicle figures."""
    d = log.data
    t = d["time"].to_numpy()
    out: dict[str, Any] = {
        "samples": int(len(d)),
        "duration": float(t[-1] - t[0]) if len(t) else 0.0,
        "sample_rate": float((len(t) - 1) / (t[-1] - t[0])) if len(t) > 1 and t[-1] > t[0] else None,
        "channels": list(d.columns),
        "status": log.metadata.get("status"),
        "scenario": log.metadata.get("scenario", {}).get("name") if isinstance(log.metadata.get("scenario"), dict) else log.metadata.get("scenario"),
        "scheme": log.metadata.get("scheme"),
        "seed": log.metadata.get("seed"),
    }
    if len(d) == 0:  # a crashed run's log with no complete second: nothing more to say
        return out
    if "station" in d:
        out["distance_along_road"] = float(d["station"].iloc[-1] - d["station"].iloc[0])
    if "lateral_offset" in d:
        off = d["lateral_offset"].to_numpy()
        out["rms_lateral_offset"] = float(np.sqrt(np.mean(off ** 2)))
        out["max_abs_lateral_offset"] = float(np.max(np.abs(off)))
    if "steering_angle" in d:
        out["max_abs_steering_angle"] = float(np.max(np.abs(d["steering_angle"])))
    if "event" in d:
        ev = [e for e in d["event"] if e]
        out["events"] = len(ev)
    return out
