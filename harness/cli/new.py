"""``vvroll new FILE.toml``: a commented scenario template to edit, checked by the scenario loader
before it is written (docs/scenario-format.md has every key). An existing file is kept unless --force."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from harness.cli.args import UserError

TEMPLATE = '''\
# A vvroll scenario (every key: docs/scenario-format.md).
#   vvroll fly {path} --dry-run   what it commands, at the trim; flies nothing
#   vvroll fly {path} --strict    fly it on both plants and judge it (exit 1 if a gating verdict fails)
# Lines starting with "#" are options at their defaults: remove the "#" to set one.

name = "{name}"
description = "A velocity-vector roll from the +72 deg level turn to -60 deg, captured by 4.5 s."
duration_s = 6.0                   # s of flight, 0.01-60 (the law runs every 10 ms)
group = "custom"                   # custom: the general criteria gate (--strict); the paper's claims are
                                   #   judged on the paper's own maneuvers only (claims = "roll" etc.)
# plants = ["truth", "jsbsim"]     # the paper's 7-state model and the full JSBSim F-16 (default both)
# seed = 0                         # seeds sensor noise and turbulence

[condition]                        # the steady level turn the run starts from (trimmed on each plant)
altitude_ft = 10000.0
mach = 0.7
bank_deg = 72.0                    # or load_factor_g = 3.0

[commands]                         # each channel a list of elements, summed, added to its trim value
# roll rate (rad/s): positive is right wing down, so a roll to the left is negative. bank_capture sizes
# a pulse of at most `rate` rad/s through the roll prefilter so that bank reaches target_bank_deg.
roll_rate_rad_s = [{{kind = "bank_capture", target_bank_deg = -60.0, start_s = 0.5}}]
# stability-axis alpha (deg), e.g. [{{kind = "pulse", amplitude = 4.0, start_s = 1.0, duration_s = 2.0}}]
alpha_deg = []
# sideslip (deg); kinds: pulse, step, doublet, ramp, table, reverse_trim
beta_deg = []

# [[failures]]                     # a surface failure from t_s on (repeat the table for more)
# surface = "rudder"               # rudder (area), aileron or elevator (effectiveness)
# fraction = 0.5                   # what is left: 0 = the surface lost
# t_s = 1.0

# [controller]
# limiter = true                   # the LP command limiter (surface rates <= 1 rad/s over the horizon)
# failure_knowledge = "switch"     # what the law learns of a failure: switch | never | delayed | identified
# law = "rh-lq"                    # rh-lq (the paper's) | lqr | "python:package.module:ClassName" (docs/laws.md)

[criteria]                         # how the run is judged (docs/criteria.md)
capture_time_s = 4.5               # the bank captured (within 6 deg, and held) by this run time (s)
# disable = ["real_time_margin"]   # general criteria not judged (shown NOT EVALUATED)
'''

DEFAULT_NAME = "my-maneuver"


def template(path: Path) -> str:
    """The template for ``path``: named after its stem where that is a valid scenario name, checked by
    harness.scenario.from_dict (a template that does not load is a bug: RuntimeError)."""
    from harness import scenario as scen
    import shlex
    shown = shlex.quote("".join(c if c.isprintable() else "?" for c in str(path)))  # a shell word; TOML comments
    # take no control characters
    for name in (path.stem, DEFAULT_NAME):
        text = TEMPLATE.format(path=shown, name=name.replace("\\", "").replace('"', ""))
        try:
            scen.from_dict(tomllib.loads(text), str(path))
            return text
        except (scen.ScenarioError, tomllib.TOMLDecodeError):
            continue
    raise RuntimeError("vvroll new: the scenario template does not load")


def cmd_new(args) -> int:
    from harness import rundir
    path = Path(args.file)
    if path.suffix != ".toml":
        raise UserError(f"vvroll new: {path}: expected a file name ending in .toml")
    if path.is_symlink():
        raise UserError(f"vvroll new: {path}: is a symbolic link; refusing to write through it")
    if path.is_dir():
        raise UserError(f"vvroll new: {path}: is a folder")
    if path.exists() and not args.force:
        raise UserError(f"vvroll new: {path}: already exists; use --force to replace it")
    if not path.parent.is_dir():
        raise UserError(f"vvroll new: {path.parent}: no such folder")
    try:
        rundir.write_atomic(path, template(path))
    except OSError as exc:
        raise rundir.OutputError(f"cannot write {rundir.describe_os_error(exc)}") from None
    print(f"wrote {path}: edit it, then `vvroll fly {path} --dry-run` and `vvroll fly {path}`", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("new", help="write a commented scenario template (FILE.toml) to edit and fly")
    p.add_argument("file", metavar="FILE.toml", help="the scenario file to write")
    p.add_argument("--force", action="store_true", help="replace FILE.toml if it exists")
    p.set_defaults(func=cmd_new)
