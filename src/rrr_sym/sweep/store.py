"""A study's output folder: the chunk files on Parquet, whether a chunk is done, and what the folder holds.

A chunk is ``chunks/chunk-NNNNNN.parquet``, tagged with the study's digest
and its index: a file of another study, of another chunk or with too few
rows is not done (and is recomputed).  ``study.json`` says whose folder it
is: a folder of another study is refused unless restarted.
"""
from __future__ import annotations

import io
import json
import pathlib
import shutil

import numpy as np

from .._core import files
from .errors import StudyError, StudyFailed
from .spec import STUDY_FORMAT, Study

__all__ = ["need_pandas", "chunk_path", "chunk_done", "parquet_bytes", "prepare_folder", "folder_state", "read_table",
           "write_parquet", "write_csv", "ROW_GROUP_RUNS"]

#: The runs of a row group of ``table.parquet`` (its chunks joined up to this many rows).
ROW_GROUP_RUNS = 65536


def need_pandas(what: str = "a study") -> None:
    """A `StudyError` saying how to install them unless pandas and pyarrow can be imported.

    Parameters
    ----------
    what : str
        What needs them, first in the message.
    """
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError:
        raise StudyError(f"{what} writes its table as Parquet, which needs pandas and pyarrow: "
                         "pip install \"rrr_sym[sweep]\"") from None


def chunk_path(folder: pathlib.Path, i: int) -> pathlib.Path:
    """The file of chunk ``i`` in the study folder ``folder``.

    Parameters
    ----------
    folder : pathlib.Path
    i : int
    """
    return folder / "chunks" / f"chunk-{i:06d}.parquet"


def chunk_done(study: Study, i: int) -> bool:
    """Whether chunk ``i`` is in the folder, of this study and complete (a file that cannot be read is redone).

    Parameters
    ----------
    study : Study
    i : int
    """
    import pyarrow.parquet as pq

    path = chunk_path(study.out, i)
    if not path.is_file():
        return False
    try:
        meta = pq.read_metadata(path)
        tags = meta.metadata or {}
        rows = min(study.runs, (i + 1) * study.chunk_size) - i * study.chunk_size
        return tags.get(b"rrr_sym.digest") == study.digest.encode() and tags.get(b"rrr_sym.chunk") == str(i).encode() \
            and meta.num_rows == rows
    except Exception:  # noqa: BLE001  (any unreadable file is recomputed, never trusted)
        return False


def parquet_bytes(table, tags: dict) -> bytes:
    """``table`` as the bytes of a Parquet file whose schema metadata also holds ``tags``.

    Parameters
    ----------
    table : pandas.DataFrame
    tags : dict
        Name -> value, written as text (``rrr_sym.digest``, ``rrr_sym.chunk``).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata((arrow.schema.metadata or {}) | {k.encode(): str(v).encode()
                                                                           for k, v in tags.items()})
    sink = io.BytesIO()
    pq.write_table(arrow, sink)
    return sink.getvalue()


def prepare_folder(study: Study, restart: bool) -> None:
    """The output folder for this study: new, or one of the same study (resumed), or restarted; else refused.

    Parameters
    ----------
    study : Study
    restart : bool
        Discard the chunks and samples the folder holds, also another study's.
    """
    folder = study.out
    marker = folder / "study.json"
    if marker.is_file():
        try:
            old = json.loads(marker.read_text())
            same = old.get("format") == STUDY_FORMAT and old.get("digest") == study.digest
        except (OSError, ValueError):
            same = False
        if not same and not restart:
            raise StudyError(f"{folder}: holds the results of another study, or of this one with settings that "
                             f"change its rows{_what_differs(old, study)} (study.json); rerun with --restart to "
                             "discard them, or give another --out")
        if restart:
            shutil.rmtree(folder / "chunks", ignore_errors=True)
            shutil.rmtree(folder / "samples", ignore_errors=True)
    elif folder.exists() and any(folder.iterdir()):
        raise StudyError(f"{folder}: the folder exists and is not a study's (no study.json); give another --out "
                         "or an empty folder")
    (folder / "chunks").mkdir(parents=True, exist_ok=True)
    if study.recorded:
        (folder / "samples").mkdir(exist_ok=True)
    files.write_text_atomically(marker, files.to_json(study.meta()))


def _what_differs(old: dict, study: Study) -> str:
    """A hint at what changed since the folder's study.json (the keys a user edits most), or ''."""
    new = study.meta()
    if not isinstance(old, dict):
        return ""
    for key, text in (("study", "another study file"), ("chunk_size", "another chunk size"),
                      ("axes", "other axes"), ("samples", "another number of samples"), ("seed", "another seed"),
                      ("groups", "another base task"), ("metrics", "other metrics"), ("recorded", "other [record] runs")):
        if old.get(key) != new.get(key):
            if key == "chunk_size":
                return f": {text} ({old.get(key)} there, {new.get(key)} now; --chunk-size {old.get(key)} resumes it)"
            return f": {text}"
    return ""


def folder_state(study: Study) -> str:
    """What the output folder holds for this study: a line for ``--dry-run``."""
    marker = study.out / "study.json"
    if not study.out.exists() or (not marker.is_file() and not any(study.out.iterdir())):
        return f"{study.out}/ is new"
    if not marker.is_file():
        return f"{study.out}/ exists and is not a study's: the run would refuse it"
    try:
        old = json.loads(marker.read_text())
        same = old.get("format") == STUDY_FORMAT and old.get("digest") == study.digest
    except (OSError, ValueError):
        old, same = None, False
    if not same:
        return (f"{study.out}/ holds another study{_what_differs(old, study)}: the run would refuse it "
                "(--restart discards it)")
    done = sum(chunk_done(study, i) for i in range(study.chunks))
    return f"{study.out}/ holds this study: {done} of {study.chunks} chunks done"


def read_table(study: Study):
    """The study's table from its chunk files, in run order (every chunk must be there)."""
    import pandas as pd
    import pyarrow.parquet as pq

    parts = []
    for i in range(study.chunks):
        if not chunk_done(study, i):
            raise StudyFailed(f"{chunk_path(study.out, i)}: missing or incomplete; rerun the study to compute it")
        parts.append(pq.read_table(chunk_path(study.out, i)).to_pandas())
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    if not np.array_equal(table["run"].to_numpy(), np.arange(study.runs)):
        raise StudyFailed(f"{study.out}: the chunks do not hold every run once, in order; rerun with --restart")
    return table


def write_parquet(study: Study, path: pathlib.Path) -> None:
    """The study's table as one Parquet file (tagged with its digest), written from its chunk files a row group at
    a time (atomically): the memory it takes is a row group's, whatever the number of runs.

    Parameters
    ----------
    study : Study
        A study whose chunks are all in its folder (`read_table` checks that).
    path : pathlib.Path
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    def write(fh):
        writer, held = None, []
        try:
            for i in range(study.chunks):
                part = pq.read_table(chunk_path(study.out, i))
                if writer is None:
                    tags = {k: v for k, v in (part.schema.metadata or {}).items() if k != b"rrr_sym.chunk"}
                    schema = part.schema.with_metadata(tags)
                    writer = pq.ParquetWriter(fh, schema)
                held.append(part.cast(schema))
                if sum(len(t) for t in held) >= ROW_GROUP_RUNS or i == study.chunks - 1:
                    writer.write_table(pa.concat_tables(held))
                    held = []
        finally:
            if writer is not None:
                writer.close()

    files.write_atomically(path, write)


def write_csv(study: Study, path: pathlib.Path) -> None:
    """The study's table as CSV, written from its chunk files a chunk at a time (atomically).

    Parameters
    ----------
    study : Study
        A study whose chunks are all in its folder (`read_table` checks that).
    path : pathlib.Path
    """
    import pyarrow.parquet as pq

    def write(fh):
        for i in range(study.chunks):
            part = pq.read_table(chunk_path(study.out, i)).to_pandas()
            fh.write(part.to_csv(index=False, header=i == 0).encode("utf-8"))

    files.write_atomically(path, write)
