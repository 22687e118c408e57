"""The report drawn by several processes (reports.pool) is the report drawn by one: same HTML
bytes; a dead figure worker costs nothing but time; RGB figures are the same pixels as
matplotlib's RGBA PNG. Short truth runs (~10 s)."""

import base64
import dataclasses
import io
import os
import signal

import numpy as np
import pytest
from PIL import Image

from harness import scenario
from harness.run import run_scenario
from reports import plots, pool
from reports.build import build_document, load_run
from reports.render import render_html


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    dirs = []
    for name in ("vv-roll-rudder-failure", "alpha-pulse"):
        s = dataclasses.replace(scenario.resolve(name), duration_s=0.6)
        for plant in ("truth", "jsbsim"):
            assert run_scenario(s, plant, root / name / plant).status == "completed"
            dirs.append(root / name / plant)
    return dirs


def test_the_report_is_the_same_bytes_with_one_or_two_figure_processes(short_runs):
    serial = render_html(build_document([load_run(d) for d in short_runs], "TEST", workers=1))
    parallel = render_html(build_document([load_run(d) for d in short_runs], "TEST", workers=2))
    assert serial.count("data:image/png;base64,") >= 12  # both scenarios' figures, the extensions' too
    assert parallel == serial


def _square(state, key):
    return state["base"] + key * key


def _die_on_three(state, key):
    if key == 3 and os.getpid() != state["parent"]:
        os.kill(os.getpid(), signal.SIGKILL)  # only in a worker: the parent's retry computes it
    return key * 10


def _raise_on_two(state, key):
    if key == 2:
        raise ValueError("a bug in a figure")
    return key


def test_results_come_back_in_key_order_whatever_the_cost_order():
    keys = list(range(7))
    out = pool.run_ordered(_square, keys, {"base": 1}, workers=2, cost=lambda k: (k * 37) % 5)
    assert out == [1 + k * k for k in keys]


def test_a_dead_figure_worker_is_made_up_in_the_parent(capsys):
    out = pool.run_ordered(_die_on_three, list(range(6)), {"parent": os.getpid()}, workers=2)
    assert out == [k * 10 for k in range(6)]
    assert "figure worker process died" in capsys.readouterr().err


def test_an_exception_in_a_figure_is_raised_as_in_a_serial_build():
    with pytest.raises(ValueError, match="a bug in a figure"):
        pool.run_ordered(_raise_on_two, list(range(4)), None, workers=2)
    with pytest.raises(ValueError, match="a bug in a figure"):
        pool.run_ordered(_raise_on_two, list(range(4)), None, workers=1)


def test_rgb_figure_has_the_pixels_of_matplotlibs_rgba_png():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6, 2.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([0, 1, 2], [0, 1, 0.5], marker="o", label=r"$\alpha$")
    ax.legend()
    fig.tight_layout()
    reference = io.BytesIO()
    fig.savefig(reference, format="png", dpi=100)
    rgba = np.asarray(Image.open(reference))
    ours = Image.open(io.BytesIO(base64.b64decode(plots.png_b64(fig))))
    assert ours.mode == "RGB" and rgba[..., 3].min() == 255
    assert np.array_equal(np.asarray(ours), rgba[..., :3])
    fig.patch.set_alpha(0.0)  # a transparent figure keeps its alpha channel
    assert Image.open(io.BytesIO(base64.b64decode(plots.png_b64(fig)))).mode == "RGBA"


def _sleep(state, key):
    import time
    time.sleep(30)
    return key


def test_ctrl_c_while_figures_are_drawn_ends_the_workers_at_once():
    import multiprocessing
    import time

    def ctrl_c(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, ctrl_c)
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            signal.setitimer(signal.ITIMER_REAL, 0.5)  # inside: a timer firing before the with would end the session
            pool.run_ordered(_sleep, list(range(4)), None, workers=2)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert time.monotonic() - t0 < 10  # not the 30-s parts
    assert not multiprocessing.active_children()


def test_figures_drawn_while_validate_flies_are_the_report_s_own(short_runs, monkeypatch):
    """reports.early: each scenario drawn from its own runs as they end gives the HTML of the whole build;
    the report then draws only what was not drawn (or was drawn from other folders)."""
    from reports import figures
    from reports.early import EarlyFigures
    whole = render_html(build_document([load_run(d) for d in short_runs], "TEST", workers=1))
    early = EarlyFigures(["truth", "jsbsim"])
    for name in ("alpha-pulse", "vv-roll-rudder-failure"):
        early.scenario_done(name, [d for d in short_runs if d.parent.name == name])
    early.scenario_done("alpha-pulse-sensors", [short_runs[0].parent.parent / "nowhere"])  # fails: left out
    drawn = early.finish(wait=True)
    assert set(drawn.figures) == {"alpha-pulse", "vv-roll-rudder-failure"}

    def no_drawing(*args, **kwargs):
        raise AssertionError("a scenario drawn again")
    monkeypatch.setattr(figures, "scenario_figures", no_drawing)
    runs = [drawn.runs[d] for d in short_runs]  # the runs the thread loaded (and assign_cases marked)
    assert render_html(build_document(runs, "TEST", workers=1, drawn=drawn.figures)) == whole
    # drawn from other folders than the report's (here: the truth run alone): drawn again
    other = {"alpha-pulse": ((short_runs[2],), drawn.figures["alpha-pulse"][1])}
    with pytest.raises(AssertionError, match="drawn again"):
        build_document([load_run(d) for d in short_runs], "TEST", workers=1, drawn=other)


def test_the_pdf_s_libraries_load_while_the_figures_are_drawn(short_runs, tmp_path, monkeypatch):
    from reports import build
    seen = []
    real = pool.run_ordered

    def run_ordered(fn, keys, state, workers, cost=None, meanwhile=None):
        def watched(finished):
            seen.append(("meanwhile", finished()))  # False: the figure workers still at work
            meanwhile(finished)
        return real(fn, keys, state, workers, cost=cost, meanwhile=watched if meanwhile else None)
    monkeypatch.setattr(pool, "run_ordered", run_ordered)
    monkeypatch.setattr(build, "prepare_pdf", lambda: seen.append("prepare_pdf"))
    build.build_report(short_runs[:2], tmp_path / "html", generated="T", workers=2, pdf=False)
    assert seen == []  # no PDF: nothing loaded for it
    build.build_report(short_runs[:2], tmp_path / "pdf", generated="T", workers=2, pdf=True)
    assert seen[:2] == [("meanwhile", False), "prepare_pdf"]


def test_each_extension_section_is_a_task_of_its_own_and_the_report_the_same(short_runs, monkeypatch):
    from reports import sections
    runs = [load_run(d) for d in short_runs]
    whole = render_html(build_document(runs, "TEST", workers=2))
    seen = []
    real = pool.run_ordered

    def run_ordered(fn, keys, state, workers, cost=None, meanwhile=None):
        seen.extend(keys)
        return real(fn, keys, state, workers, cost=cost, meanwhile=meanwhile)
    monkeypatch.setattr(pool, "run_ordered", run_ordered)
    doc = build_document([load_run(d) for d in short_runs], "TEST", workers=2)
    again = render_html(doc)
    builders = sections.builder_keys()[1]
    assert len(builders) >= 4 and [k for k in seen if k[0] == "extension"] == [("extension", b) for b in builders]
    assert again == whole  # same sections in the same order, same bytes
    serial = [s.title for s in sorted(sections.extension_sections(runs), key=lambda s: s.order)]
    titles = [s.title for s in doc.sections]
    assert serial and titles[titles.index(serial[0]):][:len(serial)] == serial  # as one process builds them


def test_the_early_thread_freezes_the_heap_before_its_first_figure_and_the_report_gives_it_back(short_runs):
    """reports.early: the process's heap is out of the cyclic collector's sight (gc.freeze) while the early
    figures are drawn (each full collection then skips it), and build_document gives it back after its figures."""
    import gc

    from reports.early import EarlyFigures
    gc.unfreeze()
    early = EarlyFigures(["truth", "jsbsim"])
    early.scenario_done("alpha-pulse", [d for d in short_runs if d.parent.name == "alpha-pulse"])
    drawn = early.finish(wait=True)
    assert set(drawn.figures) == {"alpha-pulse"}
    assert gc.get_freeze_count() > 10_000  # the imports, the runs: frozen before the first figure
    runs = [drawn.runs[d] if d in drawn.runs else load_run(d) for d in short_runs]
    build_document(runs, "TEST", workers=1, drawn=drawn.figures)
    assert gc.get_freeze_count() == 0
