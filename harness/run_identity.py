"""A run's identity and provenance (run.json): the versions and git commit it ran with, and the
digest of the scenario as flown (campaign --resume and fly's sibling check compare it)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from dataclasses import asdict
from pathlib import Path

import numpy as np

from harness.scenario import Scenario


def versions() -> dict:
    import cvxpy
    import jsbsim
    from importlib.metadata import PackageNotFoundError, version
    try:
        vv = version("vvroll")
    except PackageNotFoundError:
        vv = "unknown"
    return {"vvroll": vv, "jsbsim": getattr(jsbsim, "__version__", "unknown"), "cvxpy": cvxpy.__version__,
            "numpy": np.__version__, "git_commit": git_commit(),
            "machine": f"{platform.machine()}, {platform.system()}, {os.cpu_count()} cores, "
                       f"python {platform.python_version()}"}


def git_commit() -> str:
    """HEAD of the checkout vvroll runs from, "+dirty" when tracked files differ from it."""
    here = Path(__file__).parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if out.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--"], cwd=here, capture_output=True, timeout=5)
        return out.stdout.strip() + ("+dirty" if dirty.returncode == 1 else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def scenario_digest(s: Scenario, as_dict: dict | None = None) -> str:
    """SHA-256 of the scenario as flown (its canonical JSON, command-line overrides included; not
    where the file lives, so the same maneuver has the same digest in any checkout). ``as_dict``:
    ``asdict(s)`` when the caller has it already (harness.run's set-up); not modified."""
    content = {k: v for k, v in (asdict(s) if as_dict is None else as_dict).items() if k != "source"}
    # the law's keys only when not the paper's law as it was before laws were selectable (issue 22): a
    # run of it keeps its identity (campaign --resume, fly's sibling check)
    ctl = content["controller"] = dict(content["controller"])  # a copy: the keys below are popped
    for key, default in (("law", "rh-lq"), ("linearization", "pointwise"), ("params", ())):
        if ctl.get(key) == default or (key == "params" and not ctl.get(key)):
            ctl.pop(key, None)
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()
