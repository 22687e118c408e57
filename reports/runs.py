"""Reading run folders for the reports (results only; never runs physics).

load_run: one folder -> the dict every report part reads ("path", "info" = run.json, "df" =
history.csv, "modes" = modes.csv, "metrics" = metrics.json (+ timing.json's controller_ms in its
summary), "scenario", "plant"); a folder that is not a usable run raises ReportInputError naming the
file and what is wrong. settings_of: every setting a run.json records, flattened, for the provenance
and comparison tables.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

# run.json keys shown elsewhere (or too bulky for the settings tables)
NOT_SETTINGS = {"trim", "derivatives", "initial_state", "versions", "scenario", "traceback", "label", "message",
                "status", "wall_s", "scenario_sha256", "plant"}
SCENARIO_NOT_SETTINGS = {"name", "description", "source", "group"}


class ReportInputError(ValueError):
    """A folder given to the report is not a run folder."""


# history.csv columns the report reads (numeric except lp_status); a table without them is foreign
HISTORY_COLUMNS = ("t_s", "phi_deg", "p_stab_rad_s", "q_rad_s", "r_stab_rad_s", "alpha_stab_deg", "beta_deg",
                   "de_rate_rad_s", "da_rate_rad_s", "dr_rate_rad_s", "p_pilot_rad_s", "p_prefilt_rad_s",
                   "p_ref_rad_s", "alpha_pilot_deg", "alpha_hq_deg", "alpha_ref_deg", "beta_pilot_deg",
                   "beta_hq_deg", "beta_ref_deg", "eps_p", "eps_alpha", "eps_beta")
MODES_COLUMNS = ("t_s", "min_damping")


def _read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ReportInputError(f"{path}: {what} is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ReportInputError(f"{path}: {what} is not valid JSON (truncated or damaged? {exc.msg} at line "
                               f"{exc.lineno})") from None
    if not isinstance(data, dict):
        raise ReportInputError(f"{path}: {what} is not a JSON object")
    return data


def _read_table(path: Path, columns: tuple, what: str) -> pd.DataFrame:
    if not path.exists() or not path.stat().st_size:
        return pd.DataFrame()
    try:
        df = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError:
        raise ReportInputError(f"{path}: {what} is not UTF-8 text (binary or damaged)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise ReportInputError(f"{path}: {what} is not a readable CSV table "
                               f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportInputError(f"{path}: {what} lacks column {missing[0]!r} (not a vvroll table?)")
    if df.empty:  # a header only (modes.csv of a law with no frozen-time analysis): no text to refuse
        return df.astype({c: float for c in columns})
    bad = [c for c in columns if not pd.api.types.is_numeric_dtype(df[c])]
    if bad:
        raise ReportInputError(f"{path}: {what} column {bad[0]!r} is not numeric (damaged?)")
    return df


def load_run(path: Path) -> dict:
    """One run folder as the report needs it; ReportInputError naming the file and what is wrong
    (missing, not UTF-8, not JSON, truncated, foreign columns) for a folder that is not a usable run.
    Timing (timing.json; older runs held it in metrics.json) goes into ``metrics["summary"]``."""
    path = Path(path)
    run_json = path / "run.json"
    if not run_json.is_file():
        raise ReportInputError(f"{path}: not a run folder (no run.json)")
    try:
        info = _read_json(run_json, "run.json")
        scen = info.get("scenario")
        if not (isinstance(scen, dict) and isinstance(scen.get("name"), str) and isinstance(info.get("plant"), str)
                and isinstance(info.get("controller_settings"), dict) and isinstance(info.get("derivatives"), dict)):
            raise ReportInputError(f"{run_json}: not a vvroll run.json (no scenario name, plant, settings or "
                                   "derivatives)")
        df = _read_table(path / "history.csv", HISTORY_COLUMNS, "history.csv")
        metrics = _read_json(path / "metrics.json", "metrics.json") if (path / "metrics.json").exists() else {}
        claims = metrics.get("claims", [])
        if not (isinstance(claims, list) and all(isinstance(c, dict) and isinstance(c.get("claim_id"), str)
                                                 and "passed" in c and "value" in c for c in claims)
                and isinstance(metrics.get("summary", {}), dict)):
            raise ReportInputError(f"{path / 'metrics.json'}: not a vvroll metrics.json (claims or summary malformed)")
        modes = _read_table(path / "modes.csv", MODES_COLUMNS, "modes.csv")
        timing_json = path / "timing.json"
        if timing_json.is_file():
            try:
                timing = _read_json(timing_json, "timing.json").get("controller_ms")
            except ReportInputError:
                timing = None  # timing is informative only; its table just lacks this run
            if isinstance(timing, dict):
                metrics.setdefault("summary", {})["controller_ms"] = timing
    except OSError as exc:
        raise ReportInputError(f"{exc.filename or path}: cannot read: {exc.strerror or exc}") from None
    return {"path": path, "info": info, "df": df, "modes": modes, "metrics": metrics,
            "scenario": info["scenario"]["name"], "plant": info["plant"]}


def flatten(tree, prefix: str = "") -> list[tuple[str, str]]:
    """Nested settings -> ("controller_settings.weights.q_alpha", "5000.0") rows, in field order."""
    rows = []
    if isinstance(tree, dict):
        for key, value in tree.items():
            if isinstance(value, dict) and value:
                rows += flatten(value, f"{prefix}{key}.")
            else:
                rows.append((f"{prefix}{key}", value if isinstance(value, str) else json.dumps(value)))
    return rows


def settings_of(info: dict) -> dict[str, str]:
    """Every setting run.json records for a run, flattened: the scenario (condition, commands,
    failures, controller, plant, sensors, atmosphere, criteria, ...) and any other setting table
    of run.json (controller_settings, and whatever other streams add), not results."""
    tree = {"scenario": {k: v for k, v in info.get("scenario", {}).items() if k not in SCENARIO_NOT_SETTINGS}}
    tree.update({k: v for k, v in info.items() if k not in NOT_SETTINGS and isinstance(v, dict)})
    return dict(flatten(tree))


