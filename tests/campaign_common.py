"""What the campaign tests share (test_campaign*.py): the four-run grid and the search campaign files,
the columns two flights of one row may differ in, and small helpers."""

import shutil
import socket
import sys
from pathlib import Path

from harness.campaign import store

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

FOUR = """
name = "four"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.6
"commands.alpha_deg[0].duration_s" = 0.3
[grid]
"condition.mach" = [0.6, 0.7]
"controller.weights.q_alpha" = [10.0, 20.0]
"""

SEARCH = """
name = "search"
base = "alpha-pulse"
plants = ["truth"]
[set]
duration_s = 0.5
[dispersions]
seed = 3
[dispersions.parameters]
"condition.mach" = {dist = "uniform", low = 0.6, high = 0.8}
"commands.alpha_deg[0].amplitude" = {dist = "normal", mean = 6.0, std = 1.0, low = 4.0, high = 8.0}
[search]
objective = "least_damping"
budget_runs = 16
popsize = 2
refine_fraction = 0.25
seed = 5
"""

# the only columns that may differ between two flights of a row: timing, where it flew, where its history went
RESULT_COLUMNS_IGNORED = {"wall_s", "cpu_s", "worker", "history"}


def write_toml(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def comparable_rows(out):
    df = store.read_frame(out).sort_values("row_id").reset_index(drop=True)
    return df.drop(columns=sorted(RESULT_COLUMNS_IGNORED)).to_json()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def copy_campaign(four, tmp_path, name="copy"):
    _, out, _ = four
    dst = tmp_path / name
    shutil.copytree(out, dst, ignore=shutil.ignore_patterns("rerun", ".vvroll.lock"))
    return dst
