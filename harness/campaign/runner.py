"""Running a campaign into its folder: the rows flown (or, with ``--resume``, the missing ones), the
table consolidated, ``campaign.json`` saying how it went; and one row rebuilt as a scenario.

A campaign folder holds ``campaign.toml`` (the file as given), ``campaign.json`` (the resolved
campaign, versions, start and end, status), ``rows.parquet`` and ``rows/`` (the table,
harness.campaign.store), ``histories/`` with ``--keep-histories`` and ``rerun/`` (rows flown again
with full output).

The folder gets the run folders' guarantees (harness.rundir): it is locked for the whole campaign
(a second campaign, or a rerun, into it is refused with the holder's pid; the lock goes with the
process, however it ends), a folder or subfolder holding a symbolic link is refused and no link is
followed, campaign.json and campaign.toml are written whole (a temporary file renamed; the end
status rewritten in place if the disk is too full for a copy). campaign.json's ``status`` says
what happened: "running" (while it runs, or if the process was killed), "completed",
"interrupted", "failed: engine did not start: ...", "failed: cannot write ...", "failed: ...";
its ``table`` says whether the rows were merged into rows.parquet at the end ("merged", "no rows", or
"not merged: ..." when the disk was too full for it: the flying completed, the rows stay in their parts).

What a folder may hold when a campaign starts (checked under the lock, before anything is
written): nothing, or a campaign's files. Rows need campaign.json (rows without it cannot be told
apart from another campaign's: refused); rows of this campaign are continued with ``--resume``
only, and refused without it; a campaign.json without rows (a campaign that flew nothing, e.g.
its engine did not start) is replaced. Every file is read strictly (read_info,
harness.campaign.store.read_table): a damaged one is refused in one line naming it, and nothing in
the folder is changed.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import sys
import time
from pathlib import Path

from harness import interrupt, rundir
from harness.campaign import store
from harness.campaign.cases import Campaign, Case, apply_overrides
from harness.campaign.store import CampaignFolderError

RETRIED_ON_RESUME = ("error", "interrupted")
INFO = "campaign.json"
SOURCE = "campaign.toml"
SUBFOLDERS = (store.PARTS, "histories", "rerun")
CAMPAIGN_ENTRIES = {INFO, SOURCE, store.TABLE, *SUBFOLDERS}

__all__ = ["CampaignFolderError", "run_campaign", "read_info", "read_folder", "summarize", "row_scenario",
           "write_row_scenario", "spec_hash"]


def spec_hash(c: Campaign) -> str:
    spec = {k: v for k, v in c.spec_dict().items() if k != "source"}  # not where the file lives
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()


def read_info(out: Path) -> dict:
    """campaign.json of the folder ``out``, checked: CampaignFolderError naming the file if it is
    missing, not UTF-8, not JSON, or not a vvroll campaign.json."""
    path = Path(out) / INFO
    if not path.is_file():
        raise CampaignFolderError(f"{out}: not a campaign folder (no {INFO})")
    try:
        info = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise CampaignFolderError(f"{path}: not UTF-8 text (damaged?)") from None
    except json.JSONDecodeError as exc:
        raise CampaignFolderError(f"{path}: not valid JSON (truncated or damaged? {exc.msg} at line {exc.lineno})") from None
    except OSError as exc:
        raise CampaignFolderError(f"{path}: cannot read: {exc.strerror or exc}") from None
    spec = info.get("campaign") if isinstance(info, dict) else None
    if not (isinstance(info, dict) and isinstance(info.get("name"), str) and isinstance(info.get("spec_sha256"), str)
            and isinstance(info.get("param_types"), dict) and isinstance(spec, dict)
            and isinstance(spec.get("base_scenario"), dict) and isinstance(spec.get("set"), dict)
            and isinstance(spec.get("modes_every_s"), (int, float))
            and all(t in ("float", "string", "bool") for t in info["param_types"].values())):
        raise CampaignFolderError(f"{path}: not a vvroll campaign.json (name, spec_sha256, param_types or the "
                                  "campaign's definition missing or malformed)")
    return info


def read_folder(out: Path):
    """(campaign.json, table) of a finished or running campaign folder, every file checked (the
    report and ``campaign rerun`` read a folder through this). Raises CampaignFolderError."""
    info = read_info(out)
    table = store.read_table(out, store.schema(info["param_types"]), info["name"])
    return info, table


class _Progress:
    """tqdm bar with done / failing / error counts and ETA."""

    def __init__(self, total: int, initial: int, name: str):
        from tqdm import tqdm
        self.bar = tqdm(total=total, initial=initial, unit="run", desc=name, file=sys.stderr, mininterval=0.5,
                        dynamic_ncols=True)
        self.failing = self.errors = 0

    def update(self, row: dict) -> None:
        self.failing += row["verdict"] != "PASS"
        self.errors += row["status"] == "error"
        self.bar.set_postfix_str(f"not passing {self.failing}, errors {self.errors}", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _existing_rows(c: Campaign, out: Path, resume: bool, table_schema) -> dict:
    """The folder's state checked against what was asked (module docstring); the rows to keep
    (digest -> row) on --resume. Raises CampaignFolderError; changes nothing."""
    entries = sorted(e.name for e in out.iterdir() if e.name != rundir.LOCK_NAME and not
                     (e.name.startswith(".") and e.name.endswith(".tmp")))
    has_rows = (out / store.TABLE).exists() or bool(store.part_files(out))
    has_info = (out / INFO).exists() or (out / INFO).is_symlink()
    if not has_info:
        if has_rows:
            raise CampaignFolderError(f"{out}: holds campaign rows but no {INFO}: cannot tell which campaign they "
                                      "belong to; give another --out")
        foreign = [e for e in entries if e not in CAMPAIGN_ENTRIES]
        if foreign:
            shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            raise CampaignFolderError(f"{out}: already holds files that are not a campaign's ({shown}); "
                                      "give another --out")
        return {}
    info = read_info(out)
    if not has_rows:
        return {}  # a campaign that flew nothing (its engine did not start, say): started afresh
    if not resume:
        raise CampaignFolderError(f"{out}: already holds the rows of campaign {info['name']!r}; --resume to "
                                  "continue it or give another --out")
    if info["spec_sha256"] != spec_hash(c):
        raise CampaignFolderError(f"{out}: --resume: this folder holds a different campaign ({info['name']!r}); "
                                  "give another --out")
    table = store.read_table(out, table_schema, c.name)
    return {r["digest"]: r for r in table.to_pylist() if r["status"] not in RETRIED_ON_RESUME}


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def _write_info(path: Path, info: dict, end: bool = False) -> None:
    text = json.dumps(info, indent=2, sort_keys=True, default=str)
    try:
        (rundir.write_status if end else rundir.write_atomic)(path, text)
    except OSError as exc:
        raise rundir.OutputError(f"cannot write {rundir.describe_os_error(exc)}") from None


def run_campaign(c: Campaign, out: Path, workers: int | None = None, scheduler: str | None = None,
                 resume: bool = False, keep_histories: bool = False, progress: bool = True) -> dict:
    """Run (or resume) campaign ``c`` into ``out``; return a summary dict. Raises CampaignFolderError
    for a folder that cannot be used (module docstring) or an engine that does not start,
    rundir.OutputError for a folder that cannot be written, KeyboardInterrupt (after saving every
    finished row)."""
    from harness.campaign.engine import EngineError, check_local_workers
    out = Path(out)
    if scheduler is None:
        try:
            check_local_workers(workers)  # before the folder is claimed: nothing is written
        except EngineError as exc:
            raise CampaignFolderError(str(exc)) from None
    lock = rundir.lock_folder(out, SUBFOLDERS)
    try:
        return _run_locked(c, out, workers, scheduler, resume, keep_histories, progress)
    finally:
        lock.close()


def _run_locked(c, out, workers, scheduler, resume, keep_histories, progress) -> dict:
    from harness.campaign.engine import Engine, EngineError
    from harness.run import versions
    types = store.param_types(c.grid, [d.path for d in c.dispersions])
    table_schema = store.schema(types)
    # rows to keep on resume: every finished run; lost (error) and interrupted runs are flown again
    existing = _existing_rows(c, out, resume, table_schema)
    rundir.remove_leftovers(out)
    info_path = out / INFO
    info = {"name": c.name, "spec_sha256": spec_hash(c), "campaign": c.spec_dict(), "param_types": types,
            "versions": versions(), "started": _now(), "status": "running",
            "scheduler": scheduler or f"LocalCluster({workers or 'one per core'})"}
    try:
        rundir.write_atomic(out / SOURCE, c.text or "")
    except OSError as exc:
        raise rundir.OutputError(f"cannot write {rundir.describe_os_error(exc)}") from None
    _write_info(info_path, info)
    rows = store.RowStore(out, table_schema, c.name)
    hist_dir = out / "histories" if keep_histories else None
    if hist_dir is not None:
        rundir.ensure_folder(hist_dir)
    total = c.n_cases
    bar = None
    counts = {"flown": 0, "skipped": 0}
    started = time.perf_counter()

    def record(row: dict) -> None:
        if c.search:
            from harness.campaign.search import objective_margin
            row["objective_margin"] = objective_margin(row, c.search.objective)
        rows.append(row)
        counts["flown"] += 1
        if bar:
            bar.update(row)

    def prepared(cases):
        for case in cases:
            if case.digest in existing:
                counts["skipped"] += 1
                if bar:
                    bar.update(existing[case.digest])
                continue
            if hist_dir is not None:
                case = Case(**{**case.__dict__, "history_path": str(hist_dir / f"row-{case.row_id:06d}.parquet")})
            yield case

    result = {}
    status = "running"
    try:
        try:
            engine = Engine(workers, scheduler).__enter__()
        except EngineError as exc:
            status = f"failed: engine did not start: {exc}"
            raise CampaignFolderError(str(exc)) from None
        try:
            bar = _Progress(total, 0, c.name) if progress else None
            if c.search:
                from harness.campaign.search import Searcher

                def evaluate_batch(cases):
                    got = {}
                    engine.run(prepared(cases), lambda r: (record(r), got.__setitem__(r["digest"], r)))
                    return [got.get(k.digest) or existing[k.digest] for k in cases]

                result = Searcher(c, evaluate_batch, slots=engine.slots()).run()
            else:
                engine.run(prepared(c.iter_cases()), record)
            status = "completed"
        finally:
            engine.__exit__(None, None, None)
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except rundir.OutputError as exc:
        status = f"failed: {exc}"
        raise
    except BaseException as exc:
        if status == "running":
            status = f"failed: {type(exc).__name__}: {exc}"
        raise
    finally:
        if bar:
            bar.close()
        table_path, merge_error = None, None
        with interrupt.deferred():  # a second Ctrl-C cannot leave campaign.json at "running"
            try:
                table_path = rows.consolidate()
            except rundir.OutputError as exc:  # a full disk: the parts stay, readers read them
                merge_error = exc
            info.update(status=status, finished=_now(), wall_s=time.perf_counter() - started,
                        flown=counts["flown"], skipped=counts["skipped"], search_result=result or None,
                        table=(f"not merged: {merge_error} (readers read the parts; `--resume` merges them)"
                               if merge_error is not None else "merged" if table_path else "no rows"))
            _write_info(info_path, info, end=True)
        if status == "interrupted":
            n = store.read_table(out).num_rows
            print(f"interrupted: {n} finished rows kept in {table_path or out}; `--resume` continues", file=sys.stderr)
        if merge_error is not None and status == "completed":
            raise merge_error
    return {"table": table_path or out / store.TABLE, **counts, "wall_s": info["wall_s"], "search": result}


def summarize(out: Path) -> dict:
    df = store.read_frame(out)
    by_status = df.status.value_counts().to_dict()
    by_verdict = df.verdict.value_counts().to_dict()
    return {"rows": len(df), "status": by_status, "verdict": by_verdict, "frame": df}


def row_scenario(out: Path, row_id: int) -> tuple[dict, dict, dict]:
    """(row, scenario raw dict, campaign.json) of a row of the campaign in ``out``, rebuilt from the
    campaign's base scenario, its fixed values and the row's parameters. Raises CampaignFolderError."""
    out = Path(out)
    info, table = read_folder(out)
    df = table.to_pandas()
    match = df[df.row_id == row_id]
    if match.empty:
        raise CampaignFolderError(f"{out}: no row {row_id} (rows {int(df.row_id.min()) if len(df) else 0}.."
                                  f"{int(df.row_id.max()) if len(df) else -1})")
    row = match.iloc[0].to_dict()
    spec = info["campaign"]
    try:
        params = json.loads(row["params_json"])
        raw = apply_overrides(spec["base_scenario"], {**spec["set"], **params})
    except (ValueError, LookupError, TypeError, AttributeError) as exc:
        raise CampaignFolderError(f"{out / store.TABLE}: row {row_id}: its parameters cannot be applied to the "
                                  f"campaign's base scenario ({exc})") from None
    raw["seed"] = int(row["seed"])
    raw["name"] = f"{info['name']}-row-{row_id}"
    raw["plants"] = [row["plant"]]
    raw["description"] = row_description(info["name"], row_id, spec, {**spec["set"], **params}, raw["seed"], row["plant"])
    return row, raw, info


def row_description(campaign: str, row_id: int, spec: dict, values: dict, seed: int, plant: str) -> str:
    """What a campaign row flies, in words, for its scenario's description: the base scenario with the
    campaign's fixed values and the row's parameters (the base's own description, which may speak of
    other values, e.g. "50 % rudder area lost" for a row that keeps 31 %, is not repeated)."""
    changed = "; ".join(f"{path} = {value:.6g}" if isinstance(value, float) else f"{path} = {value}"
                        for path, value in values.items()) or "nothing changed"
    return (f"Row {row_id} of campaign {campaign!r}: the scenario {spec.get('base', '?')!r} with {changed}; "
            f"seed {seed}; on {plant}.")


def write_row_scenario(out: Path, row_id: int) -> tuple[dict, Path, dict]:
    """The row's scenario written to ``out/rerun/row-N.toml`` (whole, never through a link)."""
    import tomli_w
    row, raw, info = row_scenario(out, row_id)
    path = Path(out) / "rerun" / f"row-{row_id}.toml"
    rundir.ensure_folder(path.parent)
    raw = _drop_none(raw)  # TOML has no null: an absent key is the default
    try:
        rundir.write_atomic(path, f"# row {row_id} of campaign {out}: {row['params_json']}\n" + tomli_w.dumps(raw))
    except OSError as exc:
        raise rundir.OutputError(f"cannot write {rundir.describe_os_error(exc)}") from None
    return row, path, info


def _drop_none(v):
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_drop_none(x) for x in v]
    return v
