"""The figures' PNG encoding (reports.plots_agg.encode_png): the same pixels as drawn, unfiltered scanlines."""

import base64
import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from reports import plots, plots_agg
from test_plots_agg import _figure


def _chunks(png: bytes) -> dict:
    out, i = {}, 8
    while i < len(png):
        n, kind = struct.unpack(">I4s", png[i:i + 8])
        out.setdefault(kind, b"")
        out[kind] += png[i + 8:i + 8 + n]
        i += 12 + n
    return out


def test_a_figure_s_png_holds_its_pixels_in_unfiltered_scanlines_with_its_dpi():
    fig = _figure(0.37)
    png = base64.b64decode(plots.png_b64(fig, 150))
    image = Image.open(io.BytesIO(png))
    assert image.mode == "RGB" and image.info["dpi"] == pytest.approx((150, 150), abs=0.05)  # whole pixels per metre
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=150)
    drawn = np.frombuffer(raw.getvalue(), np.uint8).reshape(image.height, image.width, 4)
    assert np.array_equal(np.asarray(image), drawn[:, :, :3]) and (drawn[:, :, 3] == 255).all()
    rows = np.frombuffer(zlib.decompress(_chunks(png)[b"IDAT"]), np.uint8).reshape(image.height, -1)
    assert (rows[:, 0] == 0).all()  # no scanline filtered (Pillow tried the five filters on each: 3/4 of its time)


def test_a_transparent_image_keeps_its_alpha_and_bad_arrays_are_refused():
    rgba = np.random.default_rng(4).integers(0, 256, (7, 5, 4), dtype=np.uint8)
    image = Image.open(io.BytesIO(plots_agg.encode_png(rgba, 100)))
    assert image.mode == "RGBA" and np.array_equal(np.asarray(image), rgba)
    with pytest.raises(ValueError, match=r"\(h, w, 4\) uint8 array expected, not float64 \(7, 5, 3\)"):
        plots_agg.encode_png(np.zeros((7, 5, 3)), 100)
