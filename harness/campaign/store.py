"""The campaign table: one Parquet row per run, streamed to disk as rows arrive.

Each row is written as it arrives, in a part file (``rows/part-NNNNNN.parquet``, written whole to a
temporary name and renamed: harness.rundir.write_atomic, so a killed process leaves only whole
parts and a link is never followed; every COMPACT_PARTS parts are merged into one) and the parts
are merged into ``rows.parquet`` when the campaign ends or is interrupted. Readers read both, so a
campaign killed at any point (SIGKILL included) loses no row it had received; ``--resume`` reads
the same and flies again the rows whose status is error or interrupted (the new row replaces the
old). A row that cannot be written (a full disk) stays in memory and the write raises
OutputError: the campaign stops, and --resume flies that row again.

Reading is strict: a file that is not a readable Parquet table, lacks a column of the schema or
holds another campaign's rows raises CampaignFolderError naming the file and what is wrong (the
folder is left as it is).

Columns: row_id, digest (the run's identity, ``harness.campaign.cases.case_digest``), campaign, kind, plant,
seed, params_json (this row's parameter values), ``param.<path>`` (one column per campaign
parameter), status ("completed", "diverged", "untrimmable", "error", "interrupted"), message,
verdict (FAIL if a gating criterion failed, else PASS if one passed, else NOT EVALUATED; the
status in capitals for a run that did not complete), n_pass, n_fail, n_not_evaluated, criteria
(list of {claim_id, group, figure, description, value, unit, op, threshold, verdict, gating, note}:
the paper's claims, group "paper", then the general criteria, group "general", harness.criteria),
least_damping (least damping ratio over modes.csv), max_real_s_1_s (largest pole real part, 1/s),
least_disk_margin_db, least_disk_phase_margin_deg (least frozen-time disk gain / phase margin over the run,
loops broken one at a time at the actuator commands: controller.margins; NaN in rows written before),
peak_rate_rad_s (any surface), t_end_s, lp_active_steps, objective_margin (the search objective's
margin, NaN when there is none), wall_s, cpu_s (the run's thread CPU time), worker, history (path
of the kept history, "" if none).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from harness import interrupt, rundir

TABLE = "rows.parquet"
PARTS = "rows"
COMPACT_PARTS = 256  # parts merged into one once this many were written
_PART = re.compile(r"part-(\d{6,})\.parquet")


class CampaignFolderError(Exception):
    """A campaign folder that cannot be used as asked (one line naming the folder or file and why)."""

CRITERION_TYPE = pa.struct([("claim_id", pa.string()), ("group", pa.string()), ("figure", pa.string()),
                            ("description", pa.string()), ("value", pa.float64()), ("unit", pa.string()),
                            ("op", pa.string()), ("threshold", pa.float64()), ("verdict", pa.string()),
                            ("gating", pa.bool_()), ("note", pa.string())])
BASE_FIELDS = [("row_id", pa.int64()), ("digest", pa.string()), ("campaign", pa.string()), ("kind", pa.string()),
               ("plant", pa.string()), ("seed", pa.int64()), ("params_json", pa.string())]
RESULT_FIELDS = [("status", pa.string()), ("message", pa.string()), ("verdict", pa.string()),
                 ("n_pass", pa.int64()), ("n_fail", pa.int64()), ("n_not_evaluated", pa.int64()),
                 ("criteria", pa.list_(CRITERION_TYPE)), ("least_damping", pa.float64()),
                 ("max_real_s_1_s", pa.float64()), ("peak_rate_rad_s", pa.float64()), ("t_end_s", pa.float64()),
                 ("lp_active_steps", pa.int64()), ("least_disk_margin_db", pa.float64()),
                 ("least_disk_phase_margin_deg", pa.float64()), ("objective_margin", pa.float64()), ("wall_s", pa.float64()),
                 ("cpu_s", pa.float64()), ("worker", pa.string()), ("history", pa.string())]


def schema(param_types: dict[str, str]) -> pa.Schema:
    """param_types: path -> "float" | "string" | "bool"."""
    kinds = {"float": pa.float64(), "string": pa.string(), "bool": pa.bool_()}
    params = [(f"param.{p}", kinds[t]) for p, t in param_types.items()]
    return pa.schema(BASE_FIELDS + params + RESULT_FIELDS)


def param_types(grid: dict, dispersion_paths: list[str]) -> dict[str, str]:
    out = {}
    for path, values in grid.items():
        if all(isinstance(v, bool) for v in values):
            out[path] = "bool"
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            out[path] = "float"
        else:
            out[path] = "string"
    out.update({p: "float" for p in dispersion_paths})
    return out


def _to_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def part_files(out_dir: Path) -> list[Path]:
    """The part files in the order written (their numbers)."""
    parts = Path(out_dir) / PARTS
    if not parts.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in parts.iterdir() if (m := _PART.fullmatch(p.name))]
    return [p for _, p in sorted(found)]


class RowStore:
    """Appends rows (dicts from ``harness.campaign.task.row_record``) to the campaign table in ``out_dir``:
    each row written at once (``flush_every_s = 0``) or every ``flush_every_s`` seconds."""

    def __init__(self, out_dir: Path, table_schema: pa.Schema, campaign: str, flush_every_s: float = 0.0):
        import time
        self.out_dir = Path(out_dir)
        self.schema = table_schema
        self.campaign = campaign
        self.flush_every_s = flush_every_s
        self._buffer: list[dict] = []
        self._clock = time.monotonic
        self._last_flush = self._clock()
        rundir.ensure_folder(self.out_dir / PARTS)
        rundir.remove_leftovers(self.out_dir / PARTS)
        existing = part_files(self.out_dir)
        self._next = int(_PART.fullmatch(existing[-1].name).group(1)) + 1 if existing else 0
        self._since_compact = len(existing)
        self._merged = 0  # leading parts already merged (compact leaves them)
        self._written: dict[Path, pa.Table] = {}  # parts this store wrote and still has (path -> table)

    def _flat(self, row: dict) -> dict:
        out = {k: row.get(k) for k in self.schema.names if not k.startswith("param.")}
        out["campaign"] = self.campaign
        out["params_json"] = json.dumps(row["params"], sort_keys=True)
        out.setdefault("objective_margin", math.nan)
        if out["objective_margin"] is None:
            out["objective_margin"] = math.nan
        for name in self.schema.names:
            if name.startswith("param."):
                v = row["params"].get(name[len("param."):])
                out[name] = str(v) if (v is not None and self.schema.field(name).type == pa.string()) else v
        return out

    def append(self, row: dict) -> None:
        """Keep ``row`` (and write it when due). A signal meanwhile (harness.interrupt) waits until the row
        is kept; one that came before that could take hold is raised after it is
        (tests/test_faults_campaign_rows.py)."""
        kept = False
        try:
            with interrupt.deferred():
                self._buffer.append(self._flat(row))
                kept = True
                if self._clock() - self._last_flush >= self.flush_every_s:
                    self.flush()
        except KeyboardInterrupt:
            if not kept:
                with interrupt.deferred():
                    self._buffer.append(self._flat(row))
            raise

    def _write_part(self, table: pa.Table) -> Path:
        final = self.out_dir / PARTS / f"part-{self._next:06d}.parquet"
        try:
            rundir.write_atomic(final, _to_bytes(table), durable=False)  # a rename: whole under SIGKILL
        except OSError as exc:
            raise rundir.OutputError(f"cannot write a row of the campaign table: {rundir.describe_os_error(exc)}; "
                                     "the rows written so far are kept (--resume flies the rest)") from None
        self._next += 1
        self._written[final] = table  # merged from memory, not read back
        return final

    def flush(self) -> None:
        """Write the buffered rows as one part (they stay buffered if that fails: OutputError)."""
        if not self._buffer:
            return
        self._write_part(pa.Table.from_pylist(self._buffer, schema=self.schema))
        self._buffer = []
        self._last_flush = self._clock()
        self._since_compact += 1
        if self._since_compact >= COMPACT_PARTS:
            self.compact()

    def compact(self) -> None:
        """Merge the parts written since the last merge into one (written before they are removed:
        a process killed in between leaves the same rows twice, and readers keep one of each
        digest); when the merged parts themselves number COMPACT_PARTS, merge them all. Order is kept."""
        parts = part_files(self.out_dir)
        recent = parts[min(self._merged, len(parts)):]
        if len(recent) > 1:
            self._merge(recent)
        parts = part_files(self.out_dir)
        if len(parts) >= COMPACT_PARTS:
            self._merge(parts)
            parts = part_files(self.out_dir)
        self._merged = len(parts)
        self._since_compact = 0

    def _merge(self, parts: list[Path]) -> None:
        tables = [self._written.get(p) or read_file(p, self.schema) for p in parts]
        self._write_part(pa.concat_tables(tables))
        for p in parts:
            p.unlink()
            self._written.pop(p, None)

    def consolidate(self) -> Path | None:
        """Merge everything flushed into rows.parquet (sorted by row_id) and drop the parts; None if
        there is no row at all (an engine that never started leaves no table). If rows.parquet
        cannot be written (a full disk), the parts stay (readers read them) and OutputError is raised."""
        self.flush()
        table = read_table(self.out_dir, self.schema)
        if not table.num_rows and not (self.out_dir / TABLE).exists():
            return None
        table = table.sort_by("row_id")
        try:
            rundir.write_atomic(self.out_dir / TABLE, _to_bytes(table))
        except OSError as exc:
            raise rundir.OutputError(f"cannot merge the campaign table: {rundir.describe_os_error(exc)}; its rows "
                                     f"are kept in {self.out_dir / PARTS}") from None
        for p in part_files(self.out_dir):
            p.unlink()
        return self.out_dir / TABLE


# result columns added after campaigns were first written: an older table without them reads them as null
ADDED_LATER = ("least_disk_margin_db", "least_disk_phase_margin_deg")
REQUIRED = [name for name, _ in BASE_FIELDS + RESULT_FIELDS if name not in ADDED_LATER]


def read_file(path: Path, table_schema: pa.Schema | None = None, campaign: str | None = None) -> pa.Table:
    """One Parquet file of a campaign table, checked: CampaignFolderError naming it if it is not a
    readable Parquet table, lacks a column (or has one of another type), or holds rows of another
    campaign than ``campaign``."""
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        reason = str(exc).split(". ")[0].replace(f"'{path}': ", "").replace(str(path), "").strip() or type(exc).__name__
        raise CampaignFolderError(f"{path}: not a readable Parquet table ({reason}); truncated or damaged?") from None
    names = table_schema.names if table_schema is not None else REQUIRED
    missing = [n for n in names if n not in table.column_names and n not in ADDED_LATER]
    if missing:
        raise CampaignFolderError(f"{path}: not a vvroll campaign table of this campaign (no column {missing[0]!r})")
    for name in ADDED_LATER:  # a table written before the column existed
        if name not in table.column_names:
            table = table.append_column(name, pa.nulls(table.num_rows, pa.float64()))
    if table_schema is not None:
        try:
            table = table.select(table_schema.names).cast(table_schema)
        except (pa.ArrowException, ValueError) as exc:
            raise CampaignFolderError(f"{path}: a column has the wrong type ({str(exc).splitlines()[0]})") from None
    if campaign is not None and table.num_rows:
        others = set(table.column("campaign").to_pylist()) - {campaign}
        if others:
            raise CampaignFolderError(f"{path}: holds rows of campaign {sorted(map(str, others))[0]!r}, not "
                                      f"{campaign!r}")
    return table


def read_table(out_dir: Path, table_schema: pa.Schema | None = None, campaign: str | None = None) -> pa.Table:
    """Every row of the campaign in out_dir (rows.parquet plus unmerged parts, in the order written);
    of several rows with one digest (an error row flown again by --resume) the last is kept. Each
    file is checked (read_file); raises CampaignFolderError naming the first that is not right."""
    out_dir = Path(out_dir)
    files = ([out_dir / TABLE] if (out_dir / TABLE).is_file() else []) + part_files(out_dir)
    tables = [read_file(p, table_schema, campaign) for p in files]
    if not tables:
        return (table_schema or pa.schema(BASE_FIELDS + RESULT_FIELDS)).empty_table()
    try:
        table = pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]
    except (pa.ArrowException, ValueError) as exc:
        raise CampaignFolderError(f"{out_dir}: its table files do not fit together ({str(exc).splitlines()[0]})") from None
    digests = table.column("digest").to_pylist()
    last = {d: i for i, d in enumerate(digests)}  # a row flown again (resume after an error) replaces the old
    keep = sorted(last.values())
    return table.take(keep) if len(keep) < len(digests) else table


def read_frame(out_dir: Path, table_schema: pa.Schema | None = None, campaign: str | None = None) -> pd.DataFrame:
    return read_table(out_dir, table_schema, campaign).to_pandas()
