"""Render a reports.document.Document to one self-contained HTML file and a PDF of the same content.

One Jinja2 template (templates/document.html) makes the HTML; Typst typesets the PDF from the same
Document (reports.pdf, templates/document.typ: A4, the contents with page numbers, an outline of
every heading, a running footer). Used by the run report (reports.build) and the campaign reports
(reports.campaign): build a Document, call render_document(doc, out_dir, stem).
"""

from __future__ import annotations

import sys
from pathlib import Path

import jinja2

from reports import pdf as typst_pdf
from reports.document import BulletList, Document, Figure, Section, Table, number_document

__all__ = ["number_document", "prepare_pdf", "render_document", "render_html"]


def _kind(block) -> str:
    for cls, name in ((Section, "section"), (Table, "table"), (Figure, "figure"), (BulletList, "list")):
        if isinstance(block, cls):
            return name
    return "paragraph"


def render_html(doc: Document) -> str:
    """The document as one self-contained HTML page."""
    toc = number_document(doc)
    env = jinja2.Environment(loader=jinja2.PackageLoader("reports", "templates"), autoescape=True,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["kind"] = _kind
    return env.get_template("document.html").render(doc=doc, toc=toc)


def prepare_pdf() -> None:
    """Start what the PDF uses (Typst's bindings, its library and fonts: reports.pdf.warm_up), e.g. while the
    figures are drawn: ~0.3 s CPU off the PDF's start."""
    try:
        typst_pdf.warm_up()
    except ImportError:
        pass


def render_document(doc: Document, out_dir: Path, stem: str = "report", workers: int = 1, pdf: bool = True,
                    progress=None) -> tuple[Path, Path | None]:
    """Write <stem>.html and <stem>.pdf (same content; no PDF if ``pdf`` is False) into out_dir; return
    their paths. The PDF is typeset by Typst in a thread while the HTML is rendered (reports.pdf.Typesetting);
    the PDF None, the reason on stderr, when Typst cannot make it (the HTML is written and kept).
    ``workers``: accepted for the callers' sake. ``progress``: called with a line as the work starts, or None."""
    say = progress or (lambda line: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    html_path = out_dir / f"{stem}.html"
    if not pdf:
        say("writing the HTML")
        html_path.write_text(render_html(doc), encoding="utf-8")
        return html_path, None
    say("typesetting the PDF, writing the HTML beside it")
    typesetting = typst_pdf.Typesetting(doc)
    html_path.write_text(render_html(doc), encoding="utf-8")
    try:
        pdf_bytes = typesetting.result()
    except (typst_pdf.PdfError, ImportError) as exc:
        print(f"report: PDF not written ({exc}); {html_path.name} is written", file=sys.stderr)
        return html_path, None
    pdf_path = out_dir / f"{stem}.pdf"
    pdf_path.write_bytes(pdf_bytes)
    return html_path, pdf_path
