"""Render a reports.document.Document to one self-contained HTML file and a PDF of the same content.

One Jinja2 template (templates/document.html) makes the HTML; WeasyPrint lays the same HTML out
for print (A4, the template's @media print rules): headings become the PDF outline
(bookmarks), the table of contents gets page numbers, every page a running page number.
Used by the run report (reports.build) and reusable by any other report: build a Document,
call render_document(doc, out_dir, stem).

WeasyPrint needs Pango on the machine (Debian: libpango-1.0-0 libpangoft2-1.0-0
libharfbuzz-subset0, plus a font such as fonts-dejavu-core; `.ci/run` installs them). Without
it the HTML is still written and the PDF is skipped with the reason on stderr.
"""

from __future__ import annotations

import base64
import contextlib
import gc
import io
import logging
import re
import struct
import sys
import tempfile
from pathlib import Path

import jinja2

from reports import pdf_parts
from reports.document import BulletList, Document, Figure, Section, Table

PDF_HELP = "apt-get install libpango-1.0-0 libpangoft2-1.0-0 libharfbuzz-subset0 fonts-dejavu-core"


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def number_document(doc: Document) -> list[dict]:
    """Give every section a number ("2.1") and a unique anchor, every figure and captioned table
    its number in document order; return the table of contents (title, number, anchor, level)."""
    toc, used = [], set()
    counters = {"figure": 0, "table": 0}

    def walk(sections: list[Section], prefix: str, level: int):
        for i, s in enumerate(sections, 1):
            s.number = f"{prefix}{i}"
            anchor = s.anchor or _slug(s.title)
            base, k = anchor, 2
            while anchor in used:
                anchor, k = f"{base}-{k}", k + 1
            used.add(anchor)
            s.anchor = anchor
            s.level = level
            toc.append({"title": s.title, "number": s.number, "anchor": anchor, "level": level})
            for b in s.blocks:
                if isinstance(b, Figure):
                    counters["figure"] += 1
                    b.number = counters["figure"]
                elif isinstance(b, Table) and b.caption:
                    counters["table"] += 1
                    b.number = counters["table"]
                if isinstance(b, Table):
                    b.where = f"section {s.number} ({s.title})"
            walk(s.subsections(), s.number + ".", level + 1)

    for b in doc.front:  # the first page's table(s): numbered first
        if isinstance(b, Table) and b.caption:
            counters["table"] += 1
            b.number = counters["table"]
        if isinstance(b, Table):
            b.where = "the first page"
    walk(doc.sections, "", 1)
    return toc


def _kind(block) -> str:
    for cls, name in ((Section, "section"), (Table, "table"), (Figure, "figure"), (BulletList, "list")):
        if isinstance(block, cls):
            return name
    return "paragraph"


class FigureRow(list):
    """Two half-width figures side by side (one line of the page's inline flow), in a block of their own."""


def figure_rows(blocks: list) -> list:
    """``blocks`` with each run of half-width figures cut into FigureRows of two (the last may hold one).

    For print only: two half figures fill a line (49.3 % each), so the rows are the lines the inline
    flow makes anyway, and a scenario page's pixels do not change. What changes is the page breaking:
    WeasyPrint (70) lays the inline-block figures of one long flow out again and again at each page's
    end (the appendix's 92 figures ~4 times each) and leaves much of a page blank before a heading; a
    block per row breaks between rows. Appendix A: 48 -> 28 pages, its layout's CPU halved."""
    out = []
    for b in blocks:
        if isinstance(b, Figure) and b.size == "half":
            if out and isinstance(out[-1], FigureRow) and len(out[-1]) < 2:
                out[-1].append(b)
            else:
                out.append(FigureRow([b]))
        else:
            out.append(b)
    return out


def render_html(doc: Document, for_print: bool = False) -> str:
    """The document as one self-contained HTML page; ``for_print``: the HTML the PDF is laid out from
    (a table with ``in_print`` False shows its caption and a line saying where its rows are; one with a
    ``printed`` form shows that form and a line saying where the full table is; half-width figures two
    to a block: figure_rows)."""
    toc = number_document(doc)
    env = jinja2.Environment(loader=jinja2.PackageLoader("reports", "templates"), autoescape=True,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["kind"] = _kind
    env.filters["figure_rows"] = figure_rows
    env.tests["figure_row"] = lambda b: isinstance(b, FigureRow)
    return env.get_template("document.html").render(doc=doc, toc=toc, for_print=for_print)


def prepare_pdf() -> None:
    """Import what write_pdf uses (WeasyPrint, pypdf: ~0.5 s of CPU, ~1 s of wall time), e.g. while the
    figures are drawn; nothing if WeasyPrint cannot load (write_pdf then says why)."""
    try:
        import pypdf  # noqa: F401
        import weasyprint  # noqa: F401
        from weasyprint.images import RasterImage  # noqa: F401
    except (ImportError, OSError):
        pass


def write_pdf(html: str, pdf_path: Path, base_dir: Path, workers: int = 1) -> Path | None:
    """The HTML laid out by WeasyPrint; None (and the reason on stderr) if WeasyPrint cannot load.
    ``workers`` > 1: laid out in pieces by that many processes and joined (reports.pdf_parts: the same
    pages, outline, links and destinations), the whole document at once where it cannot be split."""
    try:
        import weasyprint
    except (ImportError, OSError) as exc:  # OSError: Pango missing
        print(f"report: PDF not written: WeasyPrint unavailable ({str(exc).splitlines()[0]}); "
              f"on Debian: {PDF_HELP}", file=sys.stderr)
        return None
    for name in ("weasyprint", "fontTools"):
        logging.getLogger(name).setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory(prefix="vvroll-figures-") as figures:
        # the figures as files: WeasyPrint then parses ~1 MB of HTML instead of ~13 MB of base64
        # (about 0.6 s of a 17-s PDF); the PDF is the same
        html = images_to_files(html, Path(figures))
        with png_data_reused(), few_collections(), pango_layouts_kept():
            if workers > 1 and _pdf_in_pieces(html, pdf_path, base_dir, workers):
                return pdf_path
            weasyprint.HTML(string=html, base_url=str(base_dir)).write_pdf(str(pdf_path))
    return pdf_path


def _pdf_in_pieces(html: str, pdf_path: Path, base_dir: Path, workers: int) -> bool:
    """reports.pdf_parts, or False (the caller lays the document out whole) when the pieces cannot be
    laid out or joined: the join uses pypdf's and WeasyPrint's object model, which a newer release may
    change; the PDF is then still written, the whole-document way, and stderr says why."""
    try:
        return pdf_parts.write_pdf_parts(html, pdf_path, str(base_dir), workers)
    except Exception as exc:  # noqa: BLE001 - any failure of the faster path falls back to the reference one
        print(f"report: PDF pieces not joined ({type(exc).__name__}: {exc}); laying the PDF out whole",
              file=sys.stderr)
        return False


@contextlib.contextmanager
def few_collections(gen0_threshold: int = 50_000):
    """While the PDF is laid out: the objects alive now (validate's loaded runs, figures and HTML: ~180,000)
    frozen out of the garbage collector's passes, and a young-generation collection every
    ``gen0_threshold`` allocations instead of every 700. WeasyPrint allocates millions of boxes, and the
    collector's passes over them and over the inherited heap took 15-18 % of a piece's layout CPU (pieces
    1-3 of validate's report in a forked process: 4.9-5.0 s, 0.73-0.87 s of it in 1,013 collections; frozen
    and every 50,000: 4.2-4.3 s, 0.1 s in 12; peak memory the same, 240 MB). The pages do not depend on
    it. The forked layout processes inherit both; restored after."""
    gc.collect()
    gc.freeze()
    before = gc.get_threshold()
    gc.set_threshold(gen0_threshold, *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)
        gc.unfreeze()


@contextlib.contextmanager
def pango_layouts_kept():
    """WeasyPrint (70) frees each text box's Pango layout once the box is laid out and, to draw it, makes
    it again (a Pango context, the font description, the text and its attributes set anew). Within this
    context a layout is kept and drawn as it is when the box is drawn with the style it was laid out with
    and no justification spacing (the only things the remade layout would change): the same glyphs at the
    same places (validate's report: every page's text and pixels the same), ~20 % less of the drawing's
    CPU (validate's three comparison pages: 1.26 -> 1.02 s), ~1.5 kB kept a text box (+10 MB for those
    pages). Another WeasyPrint: its own path."""
    import weasyprint
    from weasyprint.text import line_break
    layout_class = getattr(line_break, "Layout", None)
    deactivate, reactivate = (layout_class.__dict__.get(n) for n in ("deactivate", "reactivate")) if layout_class \
        else (None, None)
    if not weasyprint.__version__.startswith("70.") or deactivate is None or reactivate is None:
        yield
        return

    def keep(self):
        self.kept = True

    def remake_unless_kept(self, style):
        if getattr(self, "kept", False) and getattr(self, "layout", None) is not None \
                and self.style is style and not self.justification_spacing:
            return
        if getattr(self, "kept", False):
            deactivate(self)
            self.kept = False
        reactivate(self, style)
    layout_class.deactivate, layout_class.reactivate = keep, remake_unless_kept
    try:
        yield
    finally:
        layout_class.deactivate, layout_class.reactivate = deactivate, reactivate


@contextlib.contextmanager
def png_data_reused():
    """WeasyPrint (70) embeds a PNG by decoding it and compressing it again with Pillow, only to keep the
    IDAT data (a PDF FlateDecode stream with PNG predictors is exactly that data). Within this context an
    8-bit RGB non-interlaced PNG's IDAT data is taken from the file as it is: the same pixels, and for the
    report's figures (written by the same Pillow with the same defaults) the same bytes, without
    compressing 120 figures again (~2.5 s of a PDF). Anything else, or another WeasyPrint, goes through
    WeasyPrint's own path."""
    from weasyprint.images import RasterImage
    original = RasterImage.__dict__.get("_get_png_data")
    if not isinstance(original, staticmethod):
        yield
        return

    def get_png_data(pillow_image):
        data = _idat_of_rgb8_png(pillow_image)
        return original.__func__(pillow_image) if data is None else data
    RasterImage._get_png_data = staticmethod(get_png_data)
    try:
        yield
    finally:
        RasterImage._get_png_data = original


def _idat_of_rgb8_png(pillow_image) -> bytes | None:
    """The IDAT data of an unread Pillow PNG image from memory if it is 8-bit RGB, not interlaced."""
    fp = getattr(pillow_image, "fp", None)
    if pillow_image.format != "PNG" or not isinstance(fp, io.BytesIO):
        return None
    png = fp.getvalue()
    if png[:8] != b"\x89PNG\r\n\x1a\n" or png[12:16] != b"IHDR" or png[24:29] != bytes((8, 2, 0, 0, 0)):
        return None  # bit depth 8, colour type 2 (RGB), deflate, adaptive filter, not interlaced
    chunks, at = [], 8
    while at + 8 <= len(png):
        length, kind = struct.unpack(">I", png[at:at + 4])[0], png[at + 4:at + 8]
        if kind == b"IDAT":
            chunks.append(png[at + 8:at + 8 + length])
        at += 12 + length
    return b"".join(chunks) or None


_DATA_PNG = re.compile(r'src="data:image/png;base64,([A-Za-z0-9+/=]*)"')


def images_to_files(html: str, folder: Path) -> str:
    """The HTML with every embedded PNG (src="data:image/png;base64,...") written to a file in
    ``folder`` and referenced by its absolute file URL instead."""
    count = 0

    def to_file(match):
        nonlocal count
        count += 1
        path = folder / f"figure-{count}.png"
        path.write_bytes(base64.b64decode(match.group(1)))
        return f'src="{path.as_uri()}"'

    return _DATA_PNG.sub(to_file, html)


def render_document(doc: Document, out_dir: Path, stem: str = "report", workers: int = 1, pdf: bool = True,
                    progress=None) -> tuple[Path, Path | None]:
    """Write <stem>.html and <stem>.pdf (same content; no PDF if ``pdf`` is False) into out_dir; return
    their paths. ``workers``: processes laying the PDF out (the HTML does not depend on it). ``progress``:
    called with a line as the HTML and the PDF start, or None."""
    say = progress or (lambda line: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say("writing the HTML")
    html = render_html(doc)
    html_path = out_dir / f"{stem}.html"
    html_path.write_text(html, encoding="utf-8")
    if not pdf:
        return html_path, None
    say("laying out the PDF")
    if any(not b.in_print or b.printed is not None for b in _blocks(doc) if isinstance(b, Table)):
        html = render_html(doc, for_print=True)
    return html_path, write_pdf(html, out_dir / f"{stem}.pdf", out_dir, workers)


def _blocks(doc: Document):
    """Every block of the document, nested sections' included."""
    stack = list(doc.front) + list(doc.sections)
    while stack:
        b = stack.pop()
        yield b
        if isinstance(b, Section):
            stack.extend(b.blocks)
