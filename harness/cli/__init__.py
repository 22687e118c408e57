"""The ``vvroll`` command line: one module per command group, sharing harness.cli.args.

  aircraft  trim, derivatives           fly       list, fly
  validate  validate (the main job)     runs      report, plot, bench
  campaign  campaign [list|rerun|bench] printing  a run's verdict lines
  export    export (ACMI, Parquet)      new       new (a scenario template)

User mistakes (bad flags, bad scenario files, out-of-envelope conditions) exit 2
with one line on stderr and no traceback. ``--strict`` claim failures exit 1.
"""

from __future__ import annotations

import gc
import os
import sys

try:
    from harness import interrupt
    from harness.cli.args import EXIT_USAGE, Parser, UserError
except KeyboardInterrupt:  # Ctrl-C while `vvroll` or `python -m harness.cli` imports this package
    print("interrupted", file=sys.stderr)
    raise SystemExit(130) from None


def build_parser() -> Parser:
    from harness.cli import aircraft, campaign, export, fly, new, runs, validate
    parser = Parser(prog="vvroll", description="Validation harness for the velocity-vector roll control law.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for module in (aircraft, fly, new, validate, runs, campaign, export):
        module.register(sub)
    return parser


def main(argv=None) -> int:
    """The command line; every exit path inside the ``try`` (a signal while the parser is built or
    the modules imported included: "interrupted", status 130, never a traceback)."""
    try:
        from harness.rundir import OutputError, describe_os_error
        from harness.threads import pin_blas_threads
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except Exception as exc:  # a Ctrl-C an import re-raised as another exception (see below)
        if interrupt.in_chain(exc) is not None:
            return _fail("interrupted", 130)
        raise
    try:
        pin_blas_threads()  # before any computing; worker processes inherit it (harness.threads)
        interrupt.install()  # SIGTERM and SIGHUP end a run like Ctrl-C (harness.interrupt)
        parser = build_parser()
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
    except Exception as exc:
        # A signal inside a call that re-raises it as another exception is that signal: numpy reports
        # one while a module loads as an ImportError; Python 3.11 wraps one raised in a class body's
        # __set_name__ (numpy's finfo, at import) in a RuntimeError, the signal as its cause.
        if (signal_exc := interrupt.in_chain(exc)) is not None:
            return _fail(f"interrupted ({str(signal_exc) or 'SIGINT'})", 130)
        if isinstance(exc, ImportError) and interrupt.received():
            return _fail(f"interrupted ({interrupt.received()})", 130)
        raise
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
    process is ending: its last full garbage collection (over CVXPY's objects
    and the runs' tables) freed nothing the operating system does not, and was ~0.65 s of the end of
    `validate`. Every file is closed by then (stdout and stderr are flushed by the interpreter); an
    in-process caller of main() keeps its collector. Nothing runs outside the handlers: a Ctrl-C at any
    point is status 130, never a traceback (an `import gc` before the try was one: 6 of 120 random
    SIGINTs during `vvroll list` ended in a KeyboardInterrupt traceback naming this file, status -2)."""
    try:
        rc = main()
    except KeyboardInterrupt:  # a signal after main's own handling (while it prints its last line)
        rc = 130
    try:
        gc.freeze()
    except KeyboardInterrupt:
        rc = 130
    return rc
