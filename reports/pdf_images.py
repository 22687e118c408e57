"""A figure's PNG in the form Typst embeds fastest, losslessly: a one-page PDF holding the PNG's own pixels.

Typst 0.15.1 (typst-pdf 0.15.1 with krilla 0.8.2, what PyPI ``typst`` 0.15.2 bundles) embeds only a JPEG as it
is: a PNG, or raw pixels (``format: (encoding: "rgb8", ...)``), is decoded (typst-library's RasterImage) and
its pixels deflated again at zlib level 6 (krilla's ``Image::from_custom`` -> ``deflate_encode``): ~1 s CPU of
the ~2.4 s the validate report's PDF took (158 figures). krilla's own PNG pass-through (krilla #331, after
0.8.2) is not in it. An image given as a PDF is embedded as it is: krilla (hayro-write) makes its page a Form
XObject and copies its streams byte for byte. So an 8-bit RGB (or grey) non-interlaced PNG without a palette
or a transparent colour goes to Typst as a one-page PDF whose image XObject is the PNG's IDAT data with
``/FlateDecode`` and the PNG predictor (``/Predictor 15``: each row's own PNG filter byte), ``/DeviceRGB``:
the same pixels (a PDF reader undoes exactly what a PNG reader undoes), nothing decoded or encoded. Any other
PNG (e.g. RGBA: reports.plots_agg.encode_png writes one when a pixel is transparent) goes as the PNG.

The page is the image at 96 pixels per inch (0.75 pt a pixel, reports.pdf.PX_TO_PT); the template sets the
printed width, the height follows the aspect ratio, as it does for a PNG. No date, no name, no path: the same
PNG gives the same bytes.
"""

from __future__ import annotations

import struct

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PT_PER_PX = 0.75  # 96 pixels per inch, as reports.pdf.PX_TO_PT
COLOURS = {0: (1, "DeviceGray"), 2: (3, "DeviceRGB")}  # PNG colour type -> (components, PDF colour space)


def png_chunks(png: bytes) -> list[tuple[bytes, bytes]]:
    """The (type, data) chunks of a PNG, in order (ValueError when it is not a whole PNG)."""
    if png[:8] != PNG_SIGNATURE:
        raise ValueError("not a PNG image (no PNG signature)")
    out, pos = [], 8
    while pos < len(png):
        if pos + 12 > len(png):
            raise ValueError("a PNG chunk is cut short")
        (length,), kind = struct.unpack(">I", png[pos:pos + 4]), png[pos + 4:pos + 8]
        if pos + 12 + length > len(png):
            raise ValueError(f"the PNG's {kind.decode('latin-1')} chunk is cut short")
        out.append((kind, png[pos + 8:pos + 8 + length]))
        pos += 12 + length
        if kind == b"IEND":
            break
    return out


def png_as_pdf(png: bytes) -> bytes | None:
    """A one-page PDF drawing ``png``'s pixels with its own compressed data (module docstring), or None when
    the PNG is of a kind a PDF image cannot hold as it is (palette, transparency, 16 bits, interlaced)."""
    chunks = png_chunks(png)
    if not chunks or chunks[0][0] != b"IHDR" or len(chunks[0][1]) != 13:
        raise ValueError("a PNG without its IHDR header first")
    width, height, depth, colour, method, filtering, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    kinds = {kind for kind, _ in chunks}
    if depth != 8 or colour not in COLOURS or (method, filtering, interlace) != (0, 0, 0) or \
            kinds & {b"PLTE", b"tRNS"} or width < 1 or height < 1:
        return None
    components, space = COLOURS[colour]
    data = b"".join(d for kind, d in chunks if kind == b"IDAT")
    w_pt, h_pt = f"{width * PT_PER_PX:g}", f"{height * PT_PER_PX:g}"
    draw = f"q {w_pt} 0 0 {h_pt} 0 0 cm /Im0 Do Q".encode("ascii")
    image = (f"<< /Type /XObject /Subtype /Image /Width {width} /Height {height} /ColorSpace /{space} "
             f"/BitsPerComponent 8 /Filter /FlateDecode /DecodeParms << /Predictor 15 /Colors {components} "
             f"/BitsPerComponent 8 /Columns {width} >> /Length {len(data)} >>\nstream\n").encode("ascii")
    objects = [b"<< /Type /Catalog /Pages 2 0 R >>",
               b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
               f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {w_pt} {h_pt}] /Resources << /XObject << /Im0 4 0 R "
               f">> >> /Contents 5 0 R >>".encode("ascii"),
               image + data + b"\nendstream",
               f"<< /Length {len(draw)} >>\nstream\n".encode("ascii") + draw + b"\nendstream"]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for number, body in enumerate(objects, 1):
        offsets.append(len(out))
        out += b"%d 0 obj\n" % number + body + b"\nendobj\n"
    xref = len(out)
    out += b"xref\n0 %d\n0000000000 65535 f \n" % (len(objects) + 1)
    out += b"".join(b"%010d 00000 n \n" % o for o in offsets)
    out += b"trailer\n<< /Size %d /Root 1 0 R >>\nstartxref\n%d\n%%%%EOF\n" % (len(objects) + 1, xref)
    return bytes(out)
