"""The report's speed-ups change no pixel and no byte (reports.plots, reports.render)."""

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
