"""The report's PDF: a reports.document.Document typeset by Typst (PyPI ``typst``, the Rust typesetter).

The Document goes to Typst as data, never as markup: every block becomes JSON (``document_data``), the
figures files beside it (each PNG as a one-page PDF of its own pixels, reports.pdf_images: Typst embeds that
as it is, a PNG it decodes and deflates again), and one template (templates/document.typ) lays them out: A4, the running
footer (the title, "page X of Y"), the contents with page numbers and leader dots, every top-level
section and every scenario page (Section css "page") starting a page, headings kept with what follows,
numbered figures and tables with their captions, half-width figures two to a row, the figures' verdict
marks, cell colours, numbers right-aligned in mono, rows never split across pages, and an outline
(bookmarks) of every heading. Text reaches Typst as strings, so nothing a run or a user wrote (``*``,
``#``, ``$``, ``<b>``) is read as markup.

What the print holds that the HTML does not decide (the same rules as the HTML report's print form had):
a Table with ``in_print`` False prints its caption and one line saying where its rows are; a Table with a
``printed`` form prints that form under the same number and caption, then a line saying where the full
table is (report.html, its section).

Deterministic: Typst uses only the fonts matplotlib ships (DejaVu; no system font), and the PDF's date is
the Document's ``generated`` time (none when that is not a date): the same Document gives the same bytes
on every machine. Typst closes every outline entry that has children; the top-level entries other than
the appendices (Section css "appendix") are opened again in the written file (``open_outline``). The PDF
is not tagged (``pdf_tags=False``, as WeasyPrint's was not): tagging cost 0.2-0.4 s of a ~2.5-s typesetting
of validate's report and 1.3 MB, and poppler's tools (pdftotext, pdftoppm) print "Syntax Error: Suspects
object is wrong type" on Typst's tagged files.
"""

from __future__ import annotations

import base64
import datetime as dt
import json
import re
import struct
import tempfile
import threading
from pathlib import Path

from reports.document import BulletList, Document, Figure, Section, Table, number_document
from reports.pdf_images import png_as_pdf

TEMPLATE = Path(__file__).parent / "templates" / "document.typ"
CONTENT_WIDTH_PT = (210.0 - 22.0) / 25.4 * 72.0  # A4 less the template's 11-mm side margins
PX_TO_PT = 0.75  # a figure's pixel printed at 96 per inch (CSS's), as the HTML report's print form had it


class PdfError(RuntimeError):
    """Typst could not make the PDF (the message says what failed and where)."""


def font_paths() -> list[str]:
    """The DejaVu fonts matplotlib ships (mpl-data/fonts/ttf): the same fonts on every machine."""
    import matplotlib
    return [str(Path(matplotlib.get_data_path()) / "fonts" / "ttf")]


def _text(s) -> str:
    """Running text as the HTML shows it: white space collapsed (table cells keep their line breaks)."""
    return " ".join(str(s).split())


_LONG_WORD = re.compile(r"[^\s-]{12,}")
_BREAK_AFTER = re.compile(r"([_+=/|])(?=\S)")
ZWSP = "\u200b"


def _cell_text(s) -> str:
    """A table cell's text with a line-break opportunity (a zero-width space) after each _ + = / | inside
    a word of 12 characters or more: Typst breaks lines only where Unicode allows (spaces, after a
    hyphen), so "hq_roll_performance_level" would run over the next cell of a narrow column (the HTML's
    print rules broke anywhere). The space is invisible; a PDF's extracted text holds it."""
    return _LONG_WORD.sub(lambda m: _BREAK_AFTER.sub(r"\1" + ZWSP, m.group()), str(s))


def _png_width_px(png: bytes) -> int:
    if png[:8] != b"\x89PNG\r\n\x1a\n" or png[12:16] != b"IHDR":
        raise PdfError("a figure is not a PNG image")
    return struct.unpack(">I", png[16:20])[0]


class _Data:
    """document_data's state: the figure files written so far."""

    def __init__(self, folder: Path):
        self.folder, self.count = folder, 0

    def figure(self, f: Figure) -> dict:
        png = base64.b64decode(f.png_b64)
        self.count += 1
        try:
            wrapped = png_as_pdf(png)  # its pixels as they are, for Typst to embed without a decode/re-encode
        except ValueError as exc:
            raise PdfError(f"figure {f.number or self.count}: {exc}") from None
        name = f"figure-{self.count}.{'pdf' if wrapped else 'png'}"
        (self.folder / name).write_bytes(wrapped or png)
        width = min(1.0, _png_width_px(png) * PX_TO_PT / CONTENT_WIDTH_PT)
        mark = f.mark and {"css": f.mark.css, "symbol": f.mark.symbol, "headline": _text(f.mark.headline),
                           "items": [_text(i) for i in f.mark.items]}
        return {"k": "figure", "n": f.number, "src": name, "half": f.size == "half", "width": round(width, 4),
                "paper": f.paper_figure, "caption": _text(f.caption), "mark": mark}

    def table(self, b: Table) -> dict:
        number = getattr(b, "number", "")
        out = {"k": "table", "n": number, "caption": _text(b.caption) if b.caption else None, "grid": None,
               "note": None}
        if not b.in_print:
            out["note"] = f"Not printed: {len(b.rows)} rows of {len(b.header)} columns ({', '.join(b.header)}), " \
                "in the HTML report."
            return out
        t = b.printed if b.printed is not None else b
        if t is b or t.header:
            out["grid"] = {"css": t.css, "widths": list(t.widths), "header": [_cell_text(h) for h in t.header],
                           "rows": [[[_cell_text(c.text), c.css, bool(c.num)] for c in row] for row in t.cells()]}
        if t is not b:
            out["note"] = (f"{t.note} " if t.note else "") + f"Condensed in print: the full table ({len(b.rows)} " \
                f"rows of {len(b.header)} columns) is Table {number} of the HTML report, {b.where}."
        elif t.note:
            out["note"] = t.note
        return out

    def blocks(self, blocks: list) -> list[dict]:
        out = []
        for b in blocks:
            if isinstance(b, Section):
                out.append(self.section(b))
            elif isinstance(b, Table):
                out.append(self.table(b))
            elif isinstance(b, Figure):
                fig = self.figure(b)
                if fig["half"] and out and out[-1]["k"] == "row" and len(out[-1]["figures"]) < 2:
                    out[-1]["figures"].append(fig)  # two half figures to a row
                elif fig["half"]:
                    out.append({"k": "row", "figures": [fig]})
                else:
                    out.append(fig)
            elif isinstance(b, BulletList):
                out.append({"k": "list", "items": [_text(i) for i in b.items], "css": b.css})
            else:
                out.append({"k": "p", "text": _text(b)})
        return out

    def section(self, s: Section) -> dict:
        return {"k": "section", "title": f"{s.number} {s.title}", "anchor": s.anchor, "level": s.level,
                "page": s.css == "page", "blocks": self.blocks(s.blocks)}


def pdf_date(generated: str) -> dict | None:
    """The Document's "generated" time ("2026-12-18 03:40") as the PDF's date; None when it is not one."""
    try:
        t = dt.datetime.strptime(generated.strip(), "%Y-%m-%d %H:%M")
    except ValueError:
        return None
    return {"year": t.year, "month": t.month, "day": t.day, "hour": t.hour, "minute": t.minute}


def document_data(doc: Document, folder: Path) -> dict:
    """The Document as the template's data (``folder``/document.json), each figure a PNG in ``folder``."""
    number_document(doc)
    data = _Data(Path(folder))
    return {"title": _text(doc.title), "generated": _text(doc.generated), "date": pdf_date(doc.generated),
            "banner": [{"group": _text(b.group), "headline": _text(b.headline), "css": b.css, "gates": _text(b.gates),
                        "details": [_text(d) for d in b.details]} for b in doc.banner],
            "front": data.blocks(doc.front), "intro": [_text(p) for p in doc.intro],
            "sections": [data.section(s) for s in doc.sections]}


class Typesetting:
    """A PDF typeset beside the caller: the Document's data and figure files are written at once (in the
    calling thread: nothing of the Document is read after), then Typst compiles in a thread of its own
    (it releases the GIL), so e.g. the HTML is rendered meanwhile; :meth:`result` waits for the bytes.
    A PdfError (or ImportError: no Typst) is raised by result(), never by the constructor."""

    def __init__(self, doc: Document):
        self._opened = [s.css != "appendix" for s in doc.sections]
        self._pdf, self._error, self._thread = None, None, None
        self._tmp = tempfile.TemporaryDirectory(prefix="vvroll-pdf-")
        folder = Path(self._tmp.name)
        try:
            data = document_data(doc, folder)
        except PdfError as exc:
            self._error = exc
            self._tmp.cleanup()
            return
        (folder / "document.json").write_text(json.dumps(data, ensure_ascii=False), encoding="utf-8")
        (folder / "main.typ").write_bytes(TEMPLATE.read_bytes())
        # not a daemon: on Ctrl-C the process waits for Typst (~1 s) and its temporary folder is removed
        self._thread = threading.Thread(target=self._compile, args=(folder,), name="vvroll-typst")
        self._thread.start()

    def _compile(self, folder: Path) -> None:
        try:
            self._pdf = _compile(folder)
        except BaseException as exc:  # PdfError, ImportError: raised again by result()
            self._error = exc
        finally:
            self._tmp.cleanup()

    def result(self) -> bytes:
        """The PDF's bytes (PdfError with Typst's message when it could not be made)."""
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return open_outline(self._pdf, self._opened)


def _compile(folder: Path) -> bytes:
    import typst
    try:
        return typst.compile(str(folder / "main.typ"), root=str(folder), font_paths=font_paths(),
                             ignore_system_fonts=True, pdf_tags=False)
    except typst.TypstError as exc:
        raise PdfError(f"Typst could not typeset the PDF: {_one_line(exc)}") from None


def typeset(doc: Document) -> bytes:
    """The PDF's bytes; PdfError with Typst's message when it cannot be made."""
    return Typesetting(doc).result()


def warm_up() -> None:
    """Typeset one line in the template's fonts: a process's first typesetting pays Typst's start (its
    library, the fonts: ~0.3 s CPU, ~0.45 s wall), which the report's PDF then does not (e.g. while the
    figures are drawn). The report's bytes are the same with or without it (tested). ImportError without
    Typst; a failure here is left for the report's own typesetting to say."""
    import typst
    with tempfile.TemporaryDirectory(prefix="vvroll-pdf-") as tmp:
        main = Path(tmp) / "main.typ"
        main.write_text('#set text(font: "DejaVu Sans")\nwarm *up* #text(font: "DejaVu Sans Mono")[1.0]\n',
                        encoding="utf-8")
        try:
            typst.compile(str(main), root=tmp, font_paths=font_paths(), ignore_system_fonts=True, pdf_tags=False)
        except typst.TypstError:
            pass


def _one_line(exc) -> str:
    message = " ".join(str(getattr(exc, "message", "") or exc).split())
    hints = [" ".join(str(h).split()) for h in (getattr(exc, "hints", None) or [])]
    return message + "".join(f" (hint: {h})" for h in hints)


def _ref(key: bytes, body: bytes) -> int | None:
    m = re.search(rb"/" + key + rb" (\d+) 0 R", body)
    return int(m.group(1)) if m else None


def open_outline(pdf: bytes, opened: list[bool]) -> bytes:
    """``pdf`` with its k-th top-level outline entry open where ``opened[k]`` (the document's k-th top-level
    section): Typst writes each entry with children closed ("/Count -n", n its direct children). Opening a
    top-level entry whose children stay closed makes its count +n exactly (its visible descendants); the sign
    is written in the minus's place, so no byte moves and the cross-reference table stays right. The bytes as
    they are when the outline is not where this expects it (another Typst's layout of the file)."""
    def body(number):
        """(where the object's text starts, its text up to endobj); Typst writes the outline's objects first."""
        m = re.search(rb"(?:^|[\r\n])%d 0 obj\b" % number, pdf)
        return (m.end(), pdf[m.end():pdf.find(b"endobj", m.end())]) if m else (None, b"")
    catalog = pdf.rfind(b"/Type/Catalog")
    start = pdf.rfind(b" obj", 0, catalog)
    root = _ref(b"Outlines", pdf[start:pdf.find(b"endobj", catalog)]) if catalog >= 0 and start >= 0 else None
    number = _ref(b"First", body(root)[1]) if root is not None else None
    out, k = bytearray(pdf), 0
    while number is not None and k < len(opened):
        start, item = body(number)
        if start is None:
            break
        count = re.search(rb"/Count -\d", item)
        if opened[k] and count:
            out[start + count.start() + len(b"/Count ")] = ord(" ")
        number, k = _ref(b"Next", item), k + 1
    return bytes(out)


def write_pdf(doc: Document, pdf_path: Path) -> Path:
    """Typeset ``doc`` into ``pdf_path`` (PdfError when Typst cannot)."""
    pdf = typeset(doc)
    Path(pdf_path).write_bytes(pdf)
    return Path(pdf_path)
