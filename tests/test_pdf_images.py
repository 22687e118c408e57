"""A figure reaches Typst as a one-page PDF of its PNG's own pixels (reports.pdf_images): the report's PDF
holds the PNG's compressed data byte for byte and decodes to the same pixels (lossless); a PNG a PDF image
cannot hold as it is (RGBA) goes as the PNG; the same Document, the same bytes."""

import base64
import io
import struct
import zlib

import numpy as np
import pytest
from pypdf import PdfReader

from reports import pdf, pdf_images
from reports.document import Document, Section
from reports.document import Figure as DocFigure
from reports.plots_agg import encode_png


def _pixels(seed=7, h=40, w=64, alpha=None) -> np.ndarray:
    """An RGBA array of noisy colours (every channel of every pixel its own value), opaque unless ``alpha``."""
    rgba = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    rgba[..., 3] = 255 if alpha is None else alpha
    return rgba


def _idat(png: bytes) -> bytes:
    return b"".join(d for kind, d in pdf_images.png_chunks(png) if kind == b"IDAT")


def _doc(*pngs) -> Document:
    return Document("images", [], [], [Section("Figures", [DocFigure(base64.b64encode(p).decode("ascii"), f"F{k}")
                                                         for k, p in enumerate(pngs)])], "TEST")


def _drawn_images(reader) -> list[np.ndarray]:
    return [np.asarray(i.image) for page in reader.pages for i in page.images]


def test_the_pdf_holds_the_pngs_own_data_and_decodes_to_its_pixels():
    """Typst 0.15.1 decoded a PNG and deflated it again (zlib 6): the PNG's level-3 IDAT was not in the PDF."""
    rgba = _pixels()
    png = encode_png(rgba, 100)
    assert png[25] == 2  # colour type 2: RGB (every pixel opaque)
    out = pdf.typeset(_doc(png))
    assert _idat(png) in out  # byte for byte: nothing decoded, nothing encoded
    (drawn,) = _drawn_images(PdfReader(io.BytesIO(out)))
    assert drawn.shape == (40, 64, 3) and np.array_equal(drawn, rgba[..., :3])


def test_the_one_page_pdf_is_the_pngs_pixels_for_rgb_and_grey():
    rgba = _pixels(3, 9, 5)
    (img,) = PdfReader(io.BytesIO(pdf_images.png_as_pdf(encode_png(rgba, 100)))).pages[0].images
    assert np.array_equal(np.asarray(img.image), rgba[..., :3])
    grey = np.random.default_rng(4).integers(0, 256, (6, 11), dtype=np.uint8)
    rows = b"".join(b"\x00" + grey[r].tobytes() for r in range(6))
    png = (pdf_images.PNG_SIGNATURE + _chunk(b"IHDR", struct.pack(">IIBBBBB", 11, 6, 8, 0, 0, 0, 0))
           + _chunk(b"IDAT", zlib.compress(rows)) + _chunk(b"IEND", b""))
    page = PdfReader(io.BytesIO(pdf_images.png_as_pdf(png))).pages[0]
    assert np.array_equal(np.asarray(page.images[0].image), grey)
    assert [float(v) for v in page.mediabox] == [0.0, 0.0, 8.25, 4.5]  # 96 pixels per inch


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def test_a_png_with_transparency_goes_to_typst_as_the_png():
    rgba = _pixels(alpha=np.arange(64, dtype=np.uint8)[None, :].repeat(40, 0))
    png = encode_png(rgba, 100)
    assert png[25] == 6 and pdf_images.png_as_pdf(png) is None  # RGBA: a PDF image needs a separate mask
    reader = PdfReader(io.BytesIO(pdf.typeset(_doc(png, encode_png(_pixels(), 100)))))
    assert len(_drawn_images(reader)) == 2


def test_the_same_document_gives_the_same_bytes():
    pngs = [encode_png(_pixels(k), 100) for k in range(3)]
    assert pdf.typeset(_doc(*pngs)) == pdf.typeset(_doc(*pngs))
    assert pdf_images.png_as_pdf(pngs[0]) == pdf_images.png_as_pdf(pngs[0])


@pytest.mark.parametrize("bad,message", [(b"GIF89a", "not a PNG image"),
                                         (pdf_images.PNG_SIGNATURE + b"\x00\x00\x00\x0dIHDR" + bytes(8), "IHDR chunk is cut short")])
def test_a_figure_that_is_not_a_whole_png_is_a_pdf_error_naming_it(bad, message):
    with pytest.raises(pdf.PdfError, match=f"figure .*: .*{message}"):
        pdf.typeset(_doc(bad))
