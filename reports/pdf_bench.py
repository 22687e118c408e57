"""Time the report's tail on run folders: ``python -m reports.pdf_bench [--repeat N] RUN_DIR...``

Builds the report's Document once (its figures drawn by 2 worker processes), then, each in a fresh process
(Typst memoizes within a process: typesetting the same Document a second time costs ~0.1 s) and after
Typst's warm-up (reports.render.prepare_pdf, as validate calls it while the figures are drawn), times the
PDF alone (reports.pdf.typeset) and the tail as validate runs it (reports.render.render_document: the PDF
typeset in a thread beside the HTML), ``--repeat`` times alternately. Prints each measure's CPU (every
thread of the process) and wall with the load average, then the medians. Nothing is asserted; compare two
trees by running this in each, in turn (docs/performance.md, "Session 12: the PDF's tail").
"""

from __future__ import annotations

import argparse
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MEASURES = ("pdf", "tail")


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def measure_one(doc_pickle: Path, what: str, out_dir: Path) -> tuple[float, float]:
    """(CPU s, wall s) of one measure on a pickled Document, in this process (warmed up first)."""
    from reports import pdf, render
    doc = pickle.loads(Path(doc_pickle).read_bytes())
    render.prepare_pdf()
    c0, w0 = _cpu_s(), time.perf_counter()
    if what == "pdf":
        pdf.typeset(doc)
    else:
        render.render_document(doc, out_dir, "report")
    return _cpu_s() - c0, time.perf_counter() - w0


def _load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3]) if Path("/proc/loadavg").exists() else "?"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m reports.pdf_bench", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dirs", nargs="*", help="run folders (each holds run.json and history.csv)")
    p.add_argument("--repeat", type=int, default=3, help="fresh processes per measure (default 3)")
    p.add_argument("--one", nargs=2, metavar=("DOC_PICKLE", "MEASURE"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        with tempfile.TemporaryDirectory(prefix="vvroll-pdf-bench-") as tmp:
            cpu, wall = measure_one(Path(args.one[0]), args.one[1], Path(tmp))
        print(f"{cpu:.3f} {wall:.3f}")
        return 0
    if not args.run_dirs or args.repeat < 1:
        print("pdf_bench: give run folders and --repeat >= 1", file=sys.stderr)
        return 2
    from reports.build import ReportInputError, build_document, load_run
    try:
        runs = [load_run(Path(d)) for d in args.run_dirs]
    except ReportInputError as exc:
        print(f"pdf_bench: {exc}", file=sys.stderr)
        return 2
    print(f"building the Document of {len(runs)} runs (figures on 2 worker processes) ...", flush=True)
    doc = build_document(runs, "BENCH", workers=2)
    results = {m: [] for m in MEASURES}
    with tempfile.TemporaryDirectory(prefix="vvroll-pdf-bench-") as tmp:
        doc_pickle = Path(tmp) / "doc.pkl"
        doc_pickle.write_bytes(pickle.dumps(doc))
        for k in range(args.repeat):
            for m in MEASURES:
                before = _load()
                out = subprocess.run([sys.executable, "-m", "reports.pdf_bench", "--one", str(doc_pickle), m],
                                     capture_output=True, text=True, check=True).stdout.split()
                cpu, wall = float(out[-2]), float(out[-1])
                results[m].append((cpu, wall))
                print(f"{k + 1}  {m:4s}  CPU {cpu:6.2f} s  wall {wall:6.2f} s  (load {before} -> {_load()})", flush=True)
    for m, label in (("pdf", "the PDF alone (reports.pdf.typeset)"),
                     ("tail", "the tail: HTML and PDF (render_document)")):
        cpu, wall = zip(*results[m])
        print(f"median  {label}: CPU {statistics.median(cpu):.2f} s, wall {statistics.median(wall):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
