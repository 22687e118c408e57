"""The report's speed-ups change no pixel and no byte (reports.plots, reports.pool)."""

import base64
import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from reports import plots


def _figure() -> Figure:
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    t = np.linspace(0, 5, 501)
    for k, ax in enumerate(axes):
        ax.plot(t, np.sin((k + 1) * t), label=r"$\alpha$ (truth)", marker="o", markevery=50, mfc="none")
        ax.axhline(0.5, ls=(0, (6, 3)), label="paper: bound")
        ax.legend(loc="best")
        ax.set_ylabel(r"$\beta$ (deg)")
    fig.suptitle("a title")
    fig.tight_layout()
    return fig


def _pixels(b64: str) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))


def test_a_figure_after_tight_layout_is_drawn_once_and_its_pixels_do_not_change():
    kept = _figure()
    raw = io.BytesIO()
    kept.savefig(raw, format="rgba", dpi=100)  # matplotlib's own path: placeholder engine kept
    w, h = (int(v) for v in kept.canvas.get_width_height())
    reference = np.frombuffer(raw.getvalue(), np.uint8).reshape(h, w, 4)[..., :3]
    fig = _figure()
    draws = []
    original = fig.draw
    fig.draw = lambda renderer: (draws.append(1), original(renderer))[1]
    got = _pixels(plots.png_b64(fig))
    assert len(draws) == 1  # matplotlib alone draws twice (a disabled pre-draw for the layout engine)
    assert got.shape == reference.shape and int(np.abs(got.astype(int) - reference).max()) == 0


def _slow_square(state, key):
    import time
    time.sleep(0.2)
    return key * key


def test_the_parent_works_meanwhile_and_learns_when_the_workers_are_done():
    from reports import pool
    seen = []

    def meanwhile(finished):
        seen.append(finished())  # just handed out: the workers are still sleeping
        while not finished():
            pass
        seen.append(finished())
    assert pool.run_ordered(_slow_square, [1, 2, 3], {}, workers=2, meanwhile=meanwhile) == [1, 4, 9]
    assert seen == [False, True]
    serial = []
    assert pool.run_ordered(_slow_square, [1, 2], {}, workers=1, meanwhile=lambda f: serial.append(f())) == [1, 4]
    assert serial == [True]


def test_figures_share_one_mathtext_parser_and_keep_their_pixels():
    def drawn(canvas_class):
        fig = Figure(figsize=(4, 3))
        canvas_class(fig)
        ax = fig.subplots()
        ax.plot([0, 1], [1, 0], label=r"$\alpha_{stab}$ (truth)")
        ax.set_ylabel(r"$\dot\delta_e$ (rad/s)")
        ax.legend()
        fig.tight_layout()
        return fig, _pixels(plots.png_b64(fig))
    (a, own), (b, shared), (c, again) = drawn(FigureCanvasAgg), drawn(plots.AggCanvas), drawn(plots.AggCanvas)
    assert b.canvas.get_renderer().mathtext_parser is c.canvas.get_renderer().mathtext_parser
    assert a.canvas.get_renderer().mathtext_parser is not b.canvas.get_renderer().mathtext_parser
    assert own.shape == shared.shape == again.shape
    assert int(np.abs(own.astype(int) - shared).max()) == 0 and int(np.abs(own.astype(int) - again).max()) == 0


def test_the_command_exits_with_main_s_status_and_its_whole_output_after_freezing_the_heap(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    env = {"PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    ok = subprocess.run([sys.executable, "-m", "harness.cli", "list"], capture_output=True, text=True, env=env)
    assert ok.returncode == 0 and "vv-roll-rudder-failure" in ok.stdout and ok.stdout.endswith("\n")
    bad = subprocess.run([sys.executable, "-m", "harness.cli", "fly", str(tmp_path / "missing.toml")],
                         capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def _parser_in_child(state, key):
    return plots.AggCanvas._mathtext is None


def test_a_forked_figure_worker_starts_its_own_mathtext_parser():
    from reports import pool
    fig = Figure(figsize=(2, 2))
    plots.AggCanvas(fig)
    fig.subplots().set_ylabel(r"$\alpha$")
    plots.png_b64(fig)  # this process's parser now holds laid-out glyphs (FreeType fonts)
    assert plots.AggCanvas._mathtext is not None
    assert pool.run_ordered(_parser_in_child, [1, 2], {}, workers=2) == [True, True]


