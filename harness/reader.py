"""A run folder read back into a run record (harness.record.RunRecord): the one reader of run folders
for judging (harness.judging), the Python API (harness.api.load_run) and the command line.

Tables are read with pandas (a missing or empty file gives an empty table: its claims are then not
evaluated); run.json gives the info; metrics.json, when present, the verdicts and summary as
they were written. reports/ keeps its own reader of the same files (it may not import harness).

Reading is strict: a file that is not UTF-8, not valid JSON or CSV, not what vvroll writes (run.json
without its scenario, a table without ``t_s`` or with text in a numeric column of
harness.schema, a metrics.json whose verdicts lack a field) raises RunFolderError, one line
naming the file and what is wrong (a folder without run.json: NotARunFolder, also a
FileNotFoundError).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from harness import schema
from harness.record import FrameTable, RunRecord


class RunFolderError(ValueError):
    """A run folder that cannot be read: one line naming the file and what is wrong."""


class NotARunFolder(RunFolderError, FileNotFoundError):
    """A folder without run.json."""


def _json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RunFolderError(f"{path}: {what} is not UTF-8 text (damaged?)") from None
    except json.JSONDecodeError as exc:
        raise RunFolderError(f"{path}: {what} is not valid JSON (truncated or damaged? {exc.msg} at line "
                             f"{exc.lineno})") from None
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: {what} is not a JSON object (not a vvroll {what})")
    return data


def read_table(path: Path, table: schema.Table | None = None, required: tuple[str, ...] = ()) -> pd.DataFrame:
    """A CSV table of a run folder; an empty DataFrame when the file is missing or empty. With
    ``table`` (harness.schema), its ``required`` columns must be there and each of its numeric
    columns present must be numeric; RunFolderError naming the file otherwise."""
    path = Path(path)
    if not path.exists() or not path.stat().st_size:
        return pd.DataFrame()
    try:
        df = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError:
        raise RunFolderError(f"{path}: {path.name} is not UTF-8 text (binary or damaged)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RunFolderError(f"{path}: {path.name} is not a readable CSV table ({first})") from None
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise RunFolderError(f"{path}: {path.name} lacks column {missing[0]!r} (not a vvroll table?)")
    if table is not None and df.empty:  # a header only (modes.csv of a law with no frozen-time analysis)
        return df.astype({c.name: float for c in table.columns if c.fmt != "text" and c.name in df.columns})
    if table is not None:
        bad = [c.name for c in table.columns if c.fmt != "text" and c.name in df.columns
               and not pd.api.types.is_numeric_dtype(df[c.name])]
        if bad:
            raise RunFolderError(f"{path}: {path.name} column {bad[0]!r} is not numeric (damaged?)")
    return df


def _verdicts(m: dict, path: Path) -> tuple[list, list, dict]:
    """metrics.json's claims, criteria and summary, each verdict with every field of ClaimResult."""
    import dataclasses

    from harness.metrics import ClaimResult
    needed = [f.name for f in dataclasses.fields(ClaimResult) if f.default is dataclasses.MISSING]
    out = []
    for key in ("claims", "criteria"):
        items = m.get(key, [])
        if not isinstance(items, list):
            raise RunFolderError(f"{path}: not a vvroll metrics.json ({key} is not a list)")
        for i, c in enumerate(items):
            lacking = [n for n in needed if not isinstance(c, dict) or n not in c]
            if lacking:
                raise RunFolderError(f"{path}: not a vvroll metrics.json ({key}[{i}] has no {lacking[0]!r})")
        out.append(items)
    summary = m.get("summary", {})
    if not isinstance(summary, dict):
        raise RunFolderError(f"{path}: not a vvroll metrics.json (summary is not an object)")
    return out[0], out[1], summary


def read_record(folder: str | Path, verdicts: bool = True) -> RunRecord:
    """The record of the run in ``folder`` (NotARunFolder if it holds no run.json; RunFolderError
    naming the file for a damaged or foreign one). With ``verdicts``, claims/criteria/summary are
    metrics.json's (as dicts), else empty."""
    folder = Path(folder)
    run_json = folder / "run.json"
    if not run_json.is_file():
        raise NotARunFolder(f"{folder}: not a run folder (no run.json)")
    info = _json(run_json, "run.json")
    scen = info.get("scenario")
    if not (isinstance(scen, dict) and isinstance(scen.get("name", ""), str) and isinstance(info.get("plant", ""), str)
            and isinstance(info.get("label") or "", str)):
        raise RunFolderError(f"{run_json}: not a vvroll run.json (no scenario, or a name, plant or label that is "
                             "not text)")
    timing = folder / "timing.csv"
    ident = folder / "identification.csv"
    record = RunRecord(info=info, history=FrameTable(read_table(folder / "history.csv", schema.HISTORY, ("t_s",))),
                       modes=FrameTable(read_table(folder / "modes.csv", schema.MODES, ("t_s", "min_damping"))),
                       timing=FrameTable(read_table(timing, schema.TIMING)) if timing.exists() else None,
                       identification=FrameTable(read_table(ident)) if ident.exists() else None)
    m_path = folder / "metrics.json"
    if verdicts and m_path.exists():
        m = _json(m_path, "metrics.json")
        record.claims, record.criteria, record.summary = _verdicts(m, m_path)
        for key in ("status", "message"):
            if key in m:
                record.info[key] = m[key]
    return record
