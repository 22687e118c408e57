"""Campaign report: reads a campaign folder's rows.parquet and campaign.json (never runs physics);
writes report.html and report.pdf, as the run report does.

The banner counts the rows as the terminal does (reports.campaign_text): pass every criterion, pass
every gating criterion (a non-gating one fails), fail a gating criterion, and the rest by status.
Then the definition, the envelope maps (reports.campaign_maps), the Monte Carlo distributions, pass
rates with 95 % Wilson intervals and sensitivity plots (reports.campaign_mc), for a worst-case search
its convergence (best margin vs runs) beside the Monte Carlo's running best margin of the same
criterion when a Monte Carlo campaign over the same box is given with it, and the worst cases per
failing criterion with the command to re-fly each. Rendered by reports.render (HTML and PDF).
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from matplotlib.figure import Figure as MplFigure

from reports.campaign_maps import envelope_section
from reports.campaign_mc import distributions_section, mark
from reports.campaign_paired import paired_section
from reports.campaign_text import FAIL_GATING, PASS_ALL, outcome_counts, outcome_text, params_text
from reports.document import FAIL, PASS, WARN, BannerLine, Cell, Document, Figure, Section, Table
from reports.plots import escape, png_b64

WORST_N = 10
WORST_PER_CRITERION = 5
LOST = ("diverged", "error", "interrupted")


class CampaignInputError(ValueError):
    """A folder given to the campaign report is not a campaign folder."""


def is_campaign_dir(path: Path) -> bool:
    path = Path(path)
    return (path / "campaign.json").exists() and ((path / "rows.parquet").exists() or (path / "rows").is_dir())


def load_campaign(path: Path) -> dict:
    path = Path(path)
    if not is_campaign_dir(path):
        raise CampaignInputError(f"{path}: not a campaign folder (no campaign.json and rows.parquet)")
    try:  # `vvroll report` checks every file first (harness.campaign.runner.read_folder); here: one line too
        info = json.loads((path / "campaign.json").read_bytes().decode("utf-8"))
        if not (isinstance(info, dict) and isinstance(info.get("campaign"), dict) and isinstance(info.get("name"), str)):
            raise CampaignInputError(f"{path / 'campaign.json'}: not a vvroll campaign.json")
        files = ([path / "rows.parquet"] if (path / "rows.parquet").exists() else []) + \
            sorted((path / "rows").glob("part-*.parquet"))
        tables = [pq.read_table(p) for p in files]
    except (UnicodeDecodeError, ValueError, OSError, pa.ArrowException) as exc:
        if isinstance(exc, CampaignInputError):
            raise
        raise CampaignInputError(f"{path}: a campaign file is unreadable ({type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not tables:
        raise CampaignInputError(f"{path}: the campaign has no rows yet")
    df = pa.concat_tables(tables, promote_options="default").to_pandas() if len(tables) > 1 else tables[0].to_pandas()
    if "digest" not in df or "row_id" not in df:
        raise CampaignInputError(f"{path}: not a vvroll campaign table (no digest or row_id column)")
    df = df.drop_duplicates("digest").sort_values("row_id").reset_index(drop=True)
    return {"path": path, "info": info, "spec": info["campaign"], "df": df, "name": info["name"]}


def criterion_frame(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (campaign row, criterion): row_id, plant, claim_id, value, threshold, op, verdict, margin."""
    recs = []
    for row_id, plant, status, crits in zip(df.row_id, df.plant, df.status, df.criteria):
        for c in crits if crits is not None else []:
            v, t = c["value"], c["threshold"]
            m = (v - t if c["op"] in (">=", ">") else t - v) if v is not None and np.isfinite(v) else np.nan
            rec = {"row_id": row_id, "plant": plant, "status": status, **c, "margin": m}
            if c.get("group") == "general":  # the general criteria beside the paper claims of the same id
                rec["claim_id"] = f"general:{c['claim_id']}"
            recs.append(rec)
    return pd.DataFrame(recs, columns=["row_id", "plant", "status", "claim_id", "group", "figure", "description",
                                       "value", "unit", "op", "threshold", "verdict", "gating", "note", "margin"])


def _params(row) -> str:
    return params_text(row["params_json"])


def _refly(camp: dict, row_id) -> str:
    return f"vvroll campaign rerun {camp['path']} {int(row_id)}"


def worst_section(camp: dict, crit: pd.DataFrame) -> Section:
    """The worst cases: for a search, the rows by objective margin; for every campaign, the runs that
    did not complete, then per criterion that fails somewhere its worst rows by margin (measured against
    its own threshold, not by damping); with no FAIL anywhere, the least-damped rows."""
    df = camp["df"]
    search = camp["spec"].get("search")
    sec = Section("Worst cases")
    sec.add("Untrimmable cells are not runs (listed in the envelope maps). `vvroll campaign rerun` re-flies a row "
            "with full history and prints the equivalent `vvroll fly` line.")
    if search:
        key, label = "objective_margin", f"{search['objective_name']} margin"
        ordered = df.assign(_k=df.objective_margin.fillna(-np.inf)).sort_values(["_k", "row_id"])
        sec.add(_rows_table(camp, crit, ordered[ordered.status != "untrimmable"].head(WORST_N), key, label,
                            f"Worst {WORST_N} cases of {camp['name']} by {label}"))
    lost = df[df.status.isin(LOST)]
    if len(lost):
        sec.add(Table(["row", "plant", "status", "message", "parameters", "re-fly"],
                      [[Cell(str(int(r.row_id)), num=True), r.plant, Cell(r.status, FAIL), r.message, _params(r),
                        _refly(camp, r.row_id)] for _, r in lost.iterrows()],
                      caption=f"Runs of {camp['name']} that did not complete"))
    failing = crit[crit.verdict == "FAIL"]
    if len(failing):
        sec.add(_per_criterion_table(camp, crit, failing))
    elif not search:
        ordered = df[~df.status.isin(LOST + ("untrimmable",))]
        ordered = ordered.assign(_k=ordered.least_damping.fillna(np.inf)).sort_values(["_k", "row_id"])
        sec.add(_rows_table(camp, crit, ordered.head(WORST_N), "least_damping", "least damping",
                            f"No criterion fails in {camp['name']}: the {WORST_N} least-damped runs"))
    return sec


def _rows_table(camp, crit, rows: pd.DataFrame, key: str, label: str, caption: str) -> Table:
    out = []
    for _, r in rows.iterrows():
        fails = crit[(crit.row_id == r.row_id) & (crit.verdict == "FAIL")].claim_id.tolist()
        out.append([Cell(str(int(r.row_id)), num=True), r.plant, Cell(r.status, PASS if r.status == "completed" else FAIL),
                    Cell(f"{r[key]:.4g}" if np.isfinite(r[key]) else "-", num=True), _params(r),
                    ", ".join(fails) or "-", _refly(camp, r.row_id)])
    return Table(["row", "plant", "status", label, "parameters", "failing criteria", "re-fly"], out, caption=caption)


def _per_criterion_table(camp: dict, crit: pd.DataFrame, failing: pd.DataFrame) -> Table:
    """Each failing criterion (gating ones first, then by how many rows fail it): its worst rows by
    margin (criterion units; < 0 fails)."""
    df = camp["df"].set_index("row_id")
    order = failing.groupby("claim_id").agg(n=("row_id", "size"), gating=("gating", lambda g: bool(g.fillna(True).any())))
    order = order.sort_values(["gating", "n"], ascending=[False, False])
    rows = []
    for claim, info in order.iterrows():
        g = failing[failing.claim_id == claim].sort_values(["margin", "row_id"], na_position="first")
        for k, (_, c) in enumerate(g.head(WORST_PER_CRITERION).iterrows()):
            r = df.loc[c.row_id]
            head = f"{claim} ({info.n} FAIL{'s' if info.n > 1 else ''}{'' if info.gating else ', not gating'})"
            rows.append([head if k == 0 else "", Cell(str(int(c.row_id)), num=True), c.plant,
                         Cell(f"{c.value:.4g} {c.unit}", FAIL if mark(c.verdict, c.gating) == "FAIL" else WARN, True),
                         f"{c.op} {c.threshold:g}", Cell(f"{c.margin:+.4g}", num=True), _params(r),
                         _refly(camp, c.row_id)])
    return Table(["criterion", "row", "plant", "measured", "pass if", "margin", "parameters", "re-fly"], rows,
                 caption=f"Worst cases of {camp['name']} per failing criterion (the {WORST_PER_CRITERION} "
                         "smallest margins of each)")


def _same_box(a: dict, b: dict) -> bool:
    box = lambda s: sorted((d["path"], d["low"], d["high"]) for d in s.get("dispersions") or [])
    return box(a) == box(b) and a["plants"] == b["plants"] and a.get("base") == b.get("base")


def search_section(camp: dict, others: list[dict]) -> Section | None:
    spec = camp["spec"]
    if not spec.get("search"):
        return None
    df = camp["df"]
    search = spec["search"]
    objective = search["objective"]
    sec = Section("Search convergence")
    mc = next((o for o in others if not o["spec"].get("search") and _same_box(spec, o["spec"])), None)
    fig = MplFigure(figsize=(8, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    vals = df.objective_margin.to_numpy(dtype=float)
    best = np.minimum.accumulate(np.where(np.isfinite(vals), vals, np.inf))
    runs = np.arange(1, len(df) + 1)
    ax.step(runs, best, where="post", color="tab:red", label="worst-case search: best margin so far")
    refine = np.flatnonzero(df.kind.to_numpy() == "search-refine")
    if len(refine):
        ax.axvspan(refine[0] + 0.5, len(df) + 0.5, color="0.92", label="local refinement (Nelder-Mead)")
    rows = [["worst-case search", str(len(df)), f"{np.nanmin(vals):.4g}" if np.isfinite(vals).any() else "-",
             _params(df.loc[int(np.nanargmin(np.where(np.isfinite(vals), vals, np.inf)))])]]
    if mc is not None:
        mcrit = criterion_frame(mc["df"])
        m = mcrit[mcrit.claim_id == objective].set_index("row_id").margin.reindex(mc["df"].row_id).to_numpy(float)
        mbest = np.minimum.accumulate(np.where(np.isfinite(m), m, np.inf))
        ax.step(np.arange(1, len(m) + 1), mbest, where="post", color="tab:blue", ls="--",
                label=f"Monte Carlo ({mc['name']}): best margin so far")
        budget = min(len(m), len(df))
        i = int(np.argmin(np.where(np.isfinite(m[:budget]), m[:budget], np.inf)))
        rows.append([f"Monte Carlo ({mc['name']})", str(budget), f"{mbest[budget - 1]:.4g}",
                     _params(mc["df"].iloc[i])])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("runs")
    ax.set_ylabel(escape(f"{search['objective_name']} margin ({objective})"))
    ax.legend(fontsize=8)
    fig.tight_layout()
    sec.add(f"Margin of {objective} (criterion units; < 0 fails) minimised by differential evolution "
            f"(population {max(5, search['popsize'] * len(spec['dispersions']))}) then Nelder-Mead, "
            f"{search['budget_runs']} runs budget." +
            ("" if mc else " Give a Monte Carlo campaign over the same box with it to compare."))
    sec.add(Figure(png_b64(fig), "Best margin vs runs."))
    sec.add(Table(["method", "runs", "least margin", "at"], rows, caption="Search against Monte Carlo at the same budget"))
    return sec


def definition_section(camp: dict) -> Section:
    spec, info = camp["spec"], camp["info"]
    rows = [["base scenario", spec["base"]], ["plants", ", ".join(spec["plants"])],
            ["fixed values", ", ".join(f"{k} = {v}" for k, v in (spec.get("set") or {}).items()) or "-"]]
    for path, vals in (spec.get("grid") or {}).items():
        rows.append([f"grid {path}", ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in vals)])
    for d in spec.get("dispersions") or []:
        rows.append([f"dispersion {d['path']}", f"{d['dist']} on [{d['low']:g}, {d['high']:g}]" +
                     (f", mean {d['mean']:g}, std {d['std']:g}" if d["dist"] == "normal" else "")])
    if spec.get("samples"):
        rows.append(["samples / seed", f"{spec['samples']} / {spec['seed']}"])
    if spec.get("search"):
        s = spec["search"]
        rows.append(["search", f"minimise {s['objective_name']} ({s['objective']}) margin, budget {s['budget_runs']} "
                               f"runs, popsize {s['popsize']}, refinement share {s['refine_fraction']:g}, seed {s['seed']}"])
    rows.append(["modes analysis interval", f"{spec.get('modes_every_s', 0.1):g} s"])
    if spec.get("margins", True) is False:  # the campaign file's margins = false (harness.campaign.spec)
        rows.append(["disk margins", "not computed (the campaign file says margins = false): their verdicts are "
                                     "NOT EVALUATED in every row"])
    for k in ("vvroll", "git_commit", "jsbsim", "cvxpy", "numpy", "machine"):
        rows.append([k, str(info.get("versions", {}).get(k, "unknown"))])
    rows += [["engine", str(info.get("scheduler", ""))], ["started / finished",
             f"{info.get('started', '')} / {info.get('finished', '')}"],
             ["status", f"{info.get('status')} ({info.get('flown', '?')} flown, {info.get('skipped', 0)} resumed)"
              + (f"; table {info['table']}" if str(info.get("table", "merged")).startswith("not merged") else "")]]
    return Section("Campaign definition and provenance", [Table(["", ""], rows)])


def campaign_banner(camp: dict) -> BannerLine:
    """The campaign's banner line: its rows counted in the words the terminal uses (campaign_text)."""
    df = camp["df"]
    counts = outcome_counts(df)
    status = df.status.value_counts().to_dict()
    details = ["status: " + ", ".join(f"{k} {v}" for k, v in sorted(status.items())),
               "a row passes when no gating criterion fails; a non-gating FAIL is a finding (--strict ignores it)"]
    flown = df[np.isfinite(df.least_damping)]
    if len(flown):
        w = flown.loc[flown.least_damping.idxmin()]
        details.append(f"least damping {w.least_damping:.3f} at row {int(w.row_id)} ({w.plant}: {_params(w)})")
    bad = sum(v for k, v in status.items() if k in ("error", "interrupted"))
    css = FAIL if bad or counts[FAIL_GATING] else (PASS if counts[PASS_ALL] == len(df) else WARN)
    return BannerLine(camp["name"], f"{len(df)} runs: {outcome_text(counts)}", css, details=details)


def build_campaign_report(dirs: list[Path], out_dir: Path, generated: str | None = None):
    """Write report.html and report.pdf (the run reports' names) for the campaign folders ``dirs``
    into out_dir; return their paths (the PDF None, the reason on stderr, when Typst cannot make it)."""
    from reports.render import render_document
    camps = [load_campaign(Path(d)) for d in dirs]
    doc = Document(title="vvroll campaign report" if len(camps) > 1 else f"vvroll campaign: {camps[0]['name']}",
                   generated=generated or dt.datetime.now().strftime("%Y-%m-%d %H:%M"))
    for camp in camps:
        crit = criterion_frame(camp["df"])
        doc.banner.append(campaign_banner(camp))
        chapter = Section(f"Campaign {camp['name']}", [camp["spec"].get("description", "")])
        for part in (definition_section(camp), envelope_section(camp, crit), distributions_section(camp, crit),
                     paired_section(camp), search_section(camp, [c for c in camps if c is not camp]), worst_section(camp, crit)):
            if part is not None:
                chapter.add(part)
        doc.sections.append(chapter)
    return render_document(doc, Path(out_dir), "report")
