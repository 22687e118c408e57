"""The pytest plugin's test items (harness.pytest_plugin; docs/pytest.md): scenario and campaign files.

A file matching ``vvroll_files`` (default ``test_*.toml``) is a campaign when it has a top-level
``base`` key (harness.campaign.spec), else a scenario (harness.scenario). It yields one item per
plant it flies among those ``--vvroll-plant`` selects, named ``<name>[<plant>]``: the node id reads
``test_roll.toml::roll-left[jsbsim]``. A file that does not load is a collection error whose text is
the loader's one line (file, key, what was expected), never a traceback.

Each item leaves a *record* (a plain dict, so it crosses a pytest-xdist worker's pipe): node id,
kind ("run" or "campaign"), label, plant, status, message, run folder and its verdicts as dicts of
harness.metrics.ClaimResult's fields. A campaign's one verdict is its pass rate against the
``min_pass_rate`` its ``[pytest]`` table states (default 1.0: every row passes).

Run folders: ``<out>/<file's folder relative to the rootdir>/<file stem>/<plant>``; a second session
into the same ``--vvroll-out`` replaces the run folders of the items it runs (harness.rundir.claim
with force: the earlier run's files and nothing else) and leaves the others as they are.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import pytest


class VvrollFailure(Exception):
    """A run or campaign that did not pass; its text is what the user reads (repr_failure)."""


def load_file(path: Path):
    """("campaign", Campaign) or ("scenario", Scenario); raises ScenarioError or CampaignError."""
    from harness import scenario as scen
    from harness.campaign import spec as cspec
    text, data = scen.read_toml(path, "a scenario or campaign")  # within the loaders' limits
    if "base" in data:
        return "campaign", cspec.from_dict(data, str(path), text)
    return "scenario", scen.from_dict(data, str(path))


def run_folder(config: pytest.Config, out_root: Path, path: Path, plant: str) -> Path:
    """``out_root/<folder of path relative to the rootdir>/<slug of its stem>/<plant>``."""
    from harness.rundir import slug
    try:
        rel = path.parent.relative_to(config.rootpath)
    except ValueError:  # a file outside the rootdir: its folder's name only
        rel = Path(slug(path.parent.name) or "outside")
    return out_root / rel / (slug(path.stem) or "scenario") / plant


class VvrollFile(pytest.File):
    def collect(self):
        from harness import scenario as scen
        from harness.campaign.spec import CampaignError
        try:
            kind, loaded = load_file(self.path)
        except (scen.ScenarioError, CampaignError) as exc:
            raise self.CollectError(str(exc)) from None
        wanted = self.config.stash[SELECTED_PLANTS]
        for plant in [p for p in scen.PLANTS if p in wanted and p in loaded.plants]:
            cls = CampaignItem if kind == "campaign" else ScenarioItem
            item = cls.from_parent(self, name=f"{loaded.name}[{plant}]", loaded=loaded, plant=plant)
            if plant == "jsbsim":
                item.add_marker(pytest.mark.slow)
            yield item


class VvrollItem(pytest.Item):
    """One (file, plant): a scenario run or a campaign."""

    def __init__(self, *, loaded, plant: str, **kw):
        super().__init__(**kw)
        self.loaded, self.plant = loaded, plant
        self.record: dict | None = None

    @property
    def folder(self) -> Path:
        return run_folder(self.config, session_state(self.config).out_root(), self.path, self.plant)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, VvrollFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, None, f"vvroll {self.kind} {self.name}"

    def judge(self, record: dict) -> None:
        """Keep the record; raise VvrollFailure when the run did not complete or a gating verdict failed."""
        from harness.verdict_text import describe_failure, gating_fails
        self.record = record
        if record["status"] != "completed" or gating_fails(record["verdicts"]):
            raise VvrollFailure(describe_failure(record["label"], record["plant"], record["status"], record["message"],
                                                 record["verdicts"], record["run_dir"]) + record.get("detail", ""))


class ScenarioItem(VvrollItem):
    kind = "run"

    def runtest(self):
        state = session_state(self.config)
        folder = self.folder
        result = state.prefetched.pop(self.nodeid, None)  # flown beforehand by --vvroll-workers
        if result is None:
            result = fly_one(self.loaded, self.plant, folder)
        self.judge(record_of_run(self.nodeid, folder, result))


def fly_one(s, plant: str, folder: Path):
    """Fly in this process into ``folder`` (replacing an earlier run there); a RunResult. A folder that
    cannot be used (a file, read-only, locked by another session) or a condition that does not trim is
    a VvrollFailure saying so."""
    from aircraft.trim import TrimError
    from harness.run import run_scenario
    from harness.rundir import OutputError
    try:
        return run_scenario(s, plant, folder, force=True)
    except OutputError as exc:
        raise VvrollFailure(f"{s.label or s.name} on {plant}: the run folder cannot be used: {exc}") from None
    except TrimError as exc:
        raise VvrollFailure(f"{s.source}: condition: {exc}") from None


def record_of_run(nodeid: str, folder: Path, result) -> dict:
    """The item's record from the run folder (what the report reads), else from the RunResult."""
    from harness.api import load_run
    label = result.label or result.scenario
    base = {"nodeid": nodeid, "kind": "run", "plant": result.plant, "run_dir": str(folder)}
    try:
        r = load_run(folder)
    except (OSError, ValueError, KeyError):  # nothing readable was written (a worker died early)
        return {**base, "label": label, "status": result.status, "message": result.message, "verdicts": []}
    verdicts = [dataclasses.asdict(c) for c in r.claims + r.criteria]
    status, message = (r.status, r.message) if r.status != "running" else (result.status, result.message)
    return {**base, "label": r.label, "status": status, "message": message, "verdicts": verdicts}


class CampaignItem(VvrollItem):
    kind = "campaign"

    def runtest(self):
        from harness.campaign import store
        from harness.campaign.runner import CampaignFolderError, run_campaign
        c = dataclasses.replace(self.loaded, plants=(self.plant,))
        folder = self.folder
        _clear_campaign_folder(folder, c.name, self.plant)
        try:
            run_campaign(c, folder, workers=session_state(self.config).workers, progress=False)
        except CampaignFolderError as exc:
            raise VvrollFailure(f"{c.name} on {self.plant}: {exc}") from None
        self.judge(campaign_record(self.nodeid, c, self.plant, folder, store.read_frame(folder)))


def _clear_campaign_folder(folder: Path, name: str, plant: str) -> None:
    """The overwrite policy for a campaign: an earlier campaign folder (campaign.json) is removed whole;
    a folder holding anything else is refused."""
    if not folder.exists():
        return
    if not folder.is_dir() or folder.is_symlink():
        raise VvrollFailure(f"{name} on {plant}: {folder} is not a folder; refusing to replace it")
    if (folder / "campaign.json").is_file():
        shutil.rmtree(folder)
    elif any(folder.iterdir()):
        raise VvrollFailure(f"{name} on {plant}: {folder} holds files that are not a campaign's; refusing to "
                            "replace them (choose another --vvroll-out)")


def campaign_record(nodeid: str, c, plant: str, folder: Path, rows) -> dict:
    """The campaign's record: one verdict, its pass rate (rows PASS / rows) against min_pass_rate; the
    rows that did not pass (up to 10) with their gating FAILs: in ``detail`` (the failure text) when the
    rate is missed, else in ``findings`` (the summary's findings section: never dropped)."""
    from harness.verdict_text import gating_fails, verdict_line
    need = 1.0 if c.min_pass_rate is None else c.min_pass_rate
    n = len(rows)
    n_pass = int((rows.verdict == "PASS").sum()) if n else 0
    rate = n_pass / n if n else math.nan
    source = "its [pytest] min_pass_rate" if c.min_pass_rate is not None else "the default (no [pytest] min_pass_rate)"
    verdict = {"claim_id": "min_pass_rate", "figure": "campaign", "value": rate, "unit": "-", "op": ">=",
               "threshold": need, "passed": n > 0 and rate >= need, "group": "campaign", "gating": True,
               "description": f"share of the {n} rows that PASS ({n_pass}), against {source}",
               "note": f"{n - n_pass} row{'s' if n - n_pass != 1 else ''} did not pass" if n else "no rows"}
    verdict["verdict"] = "PASS" if verdict["passed"] else "FAIL"
    lines = []
    bad = rows[rows.verdict != "PASS"] if n else rows
    for _, row in bad.head(10).iterrows():
        fails = gating_fails(list(row.criteria))
        what = "; ".join(verdict_line(f) for f in fails) if fails else (row.message or row.verdict)
        lines.append(f"  row {row.row_id} ({row.params_json}): {row.verdict}: {what}")
    if len(bad) > 10:
        lines.append(f"  ... and {len(bad) - 10} more rows that did not pass (rows.parquet)")
    passed = verdict["passed"]
    return {"nodeid": nodeid, "kind": "campaign", "label": c.name, "plant": plant, "status": "completed",
            "message": f"{n_pass} of {n} rows PASS", "run_dir": str(folder), "verdicts": [verdict],
            "detail": ("\n  rows that did not pass:\n" + "\n".join(lines)) if lines and not passed else "",
            "findings": [line.strip() for line in lines] if passed else []}  # within the rate: findings


SELECTED_PLANTS = pytest.StashKey[tuple]()
SESSION = pytest.StashKey[object]()  # harness.pytest_plugin.Session: options, out folder, prefetched runs


def session_state(config: pytest.Config):
    return config.stash[SESSION]
