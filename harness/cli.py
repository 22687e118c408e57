"""The ``vvroll`` command line.

User mistakes (bad flags, bad scenario files, out-of-envelope conditions) exit 2
with one line on stderr and no traceback. ``--strict`` claim failures exit 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what the user asked for; printed as one line, exit status 2."""


# argparse takes "-1e308" for an option (its own pattern knows no exponent): widen it
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # one line, status 2
        raise UserError(f"{self.prog}: {message}")


def finite_float(text: str) -> float:
    """argparse type: a finite number (inf and nan would slip past range checks)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _add_condition_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--altitude-ft", type=finite_float, default=None, help="altitude (ft), default 10000")
    p.add_argument("--mach", type=finite_float, default=None, help="Mach number, default 0.7")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--bank-deg", type=finite_float, default=None, help="turn bank angle (deg), default 72")
    g.add_argument("--load-factor", type=finite_float, default=None, help="turn load factor (g) instead of bank")


def _condition(args):
    from aircraft.condition import EnvelopeError, FlightCondition
    kw = {}
    if args.altitude_ft is not None:
        kw["altitude_ft"] = args.altitude_ft
    if args.mach is not None:
        kw["mach"] = args.mach
    if getattr(args, "bank_deg", None) is not None:
        kw["bank_deg"] = args.bank_deg
    if getattr(args, "load_factor", None) is not None:
        kw["load_factor_g"] = args.load_factor
    try:
        return FlightCondition(**kw)
    except EnvelopeError as exc:
        raise UserError(str(exc)) from None


def _plant_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trim", choices=["turn", "paper-weighted"], default="turn",
                   help="turn: trim the level turn (default); paper-weighted: the paper's level trim at "
                        "alpha_body = 6 deg, weight found (derivatives printed beside the turn's)")
    p.add_argument("--control-power", choices=["stock", "corrected"], default="stock",
                   help="stock f16.xml, or S&L's aileron/rudder power (tables per delta/20, /30 deg)")


def _config(args):
    from aircraft.config import AircraftConfig
    return AircraftConfig(control_power=args.control_power, trim=args.trim)


def _trim(condition, config=None):
    from aircraft.config import DEFAULT
    from aircraft.trim import TrimError, derivative_trim
    try:
        return derivative_trim(condition, config or DEFAULT)
    except TrimError as exc:
        raise UserError(str(exc)) from None


def cmd_trim(args) -> int:
    trim = _trim(_condition(args), _config(args))
    if args.json:
        print(json.dumps(trim.to_dict(), indent=2, sort_keys=True))
        return 0
    p, q, r = trim.rates_stab_rad_s
    rows = [
        ("condition", trim.condition.describe()),
        ("true airspeed", f"{trim.vt_fps:.2f} ft/s"), ("dynamic pressure", f"{trim.qbar_psf:.2f} psf"),
        ("alpha (body)", f"{math.degrees(trim.alpha_body_rad):.3f} deg"),
        ("beta", f"{math.degrees(trim.beta_rad):.4f} deg"),
        ("elevator", f"{math.degrees(trim.elevator_rad):.3f} deg"),
        ("aileron", f"{math.degrees(trim.aileron_rad):.4f} deg"),
        ("rudder", f"{math.degrees(trim.rudder_rad):.4f} deg"),
        ("throttle command", f"{trim.throttle_cmd_norm:.4f} (x2 in the model; >0.5 = afterburner)"),
        ("load factor Nz", f"{trim.nz_g:.4f} g"), ("turn rate", f"{math.degrees(trim.turn_rate_rad_s):.3f} deg/s"),
        ("gross weight", f"{trim.config.gross_weight_lb or 20630.0:.1f} lb ({trim.config.trim} trim, "
                         f"{trim.config.control_power} control power)"),
        ("stability-axis P, Q, R", f"{p:+.5f}, {q:+.5f}, {r:+.5f} rad/s"),
        ("max |residual|", f"{max(abs(v) for v in trim.residuals):.2e} (g, rad/s^2)"),
    ]
    for k, v in rows:
        print(f"{k:24s} {v}")
    return 0


def cmd_derivatives(args) -> int:
    from aircraft.damage import Damage
    from aircraft.derivatives import UNITS
    from aircraft.extraction import extract
    try:
        state = Damage(args.rudder_area_fraction, args.aileron_effectiveness, args.elevator_effectiveness)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    condition, config = _condition(args), _config(args)
    ds = extract(_trim(condition, config), state)
    if args.json:
        print(ds.to_json())
        return 0
    if config.trim == "paper-weighted":  # side by side with the turn trim's set
        import dataclasses
        turn = extract(_trim(condition, dataclasses.replace(config, trim="turn")), state).coefficients()
        w = _trim(condition, config).config.gross_weight_lb
        print(f"# paper-weighted: level flight, alpha_body 6 deg at {w:.0f} lb, beside the {condition.describe()} "
              f"turn at 20630 lb; control power {config.control_power}")
        print(f"{'':18s} {'paper-weighted':>14s} {'turn':>14s} {'ratio':>8s}")
        for k, v in ds.coefficients().items():
            ratio = f"{v / turn[k]:8.3f}" if turn[k] else f"{'':8s}"
            print(f"{k:18s} {v:14.6g} {turn[k]:14.6g} {ratio} {UNITS[k]}")
        return 0
    pv = ds.provenance
    print(f"# derivative set at {pv.flight_condition}, rudder area fraction {pv.rudder_area_fraction}, "
          f"aileron effectiveness {pv.aileron_effectiveness}, elevator effectiveness {pv.elevator_effectiveness}, "
          f"jsbsim {pv.jsbsim_version}")
    for k, v in ds.coefficients().items():
        print(f"{k:18s} {v: .6g} {UNITS[k]}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vvroll", description="Validation harness for the velocity-vector roll control law.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("trim", help="trim the JSBSim F-16 in a steady level turn and print it")
    _add_condition_flags(p)
    _plant_flags(p)
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("derivatives", help="extract the paper's stability-axis derivative set from JSBSim")
    _add_condition_flags(p)
    p.add_argument("--rudder-area-fraction", type=finite_float, default=1.0, help="remaining rudder area (1 = intact)")
    p.add_argument("--aileron-effectiveness", type=finite_float, default=1.0, help="remaining aileron effectiveness")
    p.add_argument("--elevator-effectiveness", type=finite_float, default=1.0, help="remaining elevator effectiveness")
    _plant_flags(p)
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=cmd_derivatives)

    from harness import commands  # list, fly, validate, report, bench
    commands.register(sub, _Parser, _add_condition_flags)
    from harness import campaign_cli  # campaign, campaign list, campaign rerun
    campaign_cli.register(sub)
    return parser


def main(argv=None) -> int:
    from harness import interrupt
    from harness.rundir import OutputError, describe_os_error
    from harness.threads import pin_blas_threads
    pin_blas_threads()  # before any computing; worker processes inherit it (harness.threads)
    interrupt.install()  # SIGTERM and SIGHUP end a run like Ctrl-C (harness.interrupt)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        rc = int(args.func(args) or 0)
    except (UserError, OutputError) as exc:
        return _fail(f"error: {exc}")
    except KeyboardInterrupt as exc:
        return _fail(f"interrupted{f' ({exc})' if str(exc) else ''}", 130)
    except BrokenPipeError:  # output piped into head & co.
        _silence_stdout()
        sys.stderr.close()
        return 0
    except OSError as exc:  # the environment, not a bug: a full disk, a read-only or vanished folder
        return _fail(f"error: {describe_os_error(exc)}")
    try:
        sys.stdout.flush()  # a full stdout must fail here, with a message, not at exit
    except BrokenPipeError:
        _silence_stdout()
        return rc
    except OSError as exc:
        return _fail(f"error: cannot write the output (stdout): {exc.strerror or exc}")
    return rc


def _fail(line: str, rc: int = EXIT_USAGE) -> int:
    """One line on stderr; stdout silenced if it is what failed (so exit does not print a traceback)."""
    try:
        sys.stdout.flush()
    except OSError:
        _silence_stdout()
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass
    return rc


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def console_main() -> int:
    """The `vvroll` command: main(), then the heap frozen (gc.freeze) for the interpreter's exit. The
    process is ending: its last full garbage collection (over WeasyPrint's, pypdf's, CVXPY's objects
    and the runs' tables) freed nothing the operating system does not, and was ~0.65 s of the end of
    `validate`. Every file is closed by then (stdout and stderr are flushed by the interpreter); an
    in-process caller of main() keeps its collector."""
    import gc
    rc = main()
    gc.freeze()
    return rc


if __name__ == "__main__":
    # run the module's imported copy, so UserError raised by harness.commands is the class caught here
    from harness.cli import console_main as _console_main
    sys.exit(_console_main())
