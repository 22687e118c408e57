"""The report's PDF typeset by Typst from the Document (reports.pdf, templates/document.typ): the same bytes
for the same Document, the outline, the footers, the contents' page numbers and links, every top-level section
and scenario page starting a page, figures two to a row, colours, fonts, text never read as markup, and a
failed typesetting that says why and keeps the HTML. Synthetic documents (no flying: ~5 s)."""

import base64
import io
import shutil
import subprocess

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image
from pypdf import PdfReader

from reports import pdf, pdf_images, plots
from reports.document import FAIL, PASS, WARN, BannerLine, BulletList, Cell, Document, Mark, Section, Table
from reports.document import Figure as DocFigure

HOSTILE = 'a *star* _under_ #set text(red) $x^2$ <b>tag</b> [bracket] @ref \\ back "quote" // not a comment'


def _png(width_in=6.0, height_in=4.0) -> str:
    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    fig.subplots().plot([0, 1, 2], [0, 1, 0])
    return plots.png_b64(fig)


def _document(generated="2026-12-18 03:40", png=None) -> Document:
    full, half = (png, png) if png else (_png(), _png(3.6, 2.6))
    fail_mark = Mark("FAIL", FAIL, "✗", "FAIL (gating): 1/2 verdicts judged on this figure pass",
                     ["beta_peak_deg 7.25 deg, needs <= 6"])
    pass_mark = Mark("PASS", PASS, "✓", "PASS: all 3 verdicts judged on this figure pass")
    matrix = Table(["run", "paper claims", "tracking"],
                   [["alpha-pulse+law=lqr", Cell("✓ 4/4", PASS), Cell("✗ 1/2\nbeta_peak_deg 7.25 deg", FAIL)],
                    ["beta-pulse", Cell("▲ 3/4", WARN), Cell("✓ 2/2", PASS)]],
                   "Every run's verdicts.", css="matrix", widths=[30, 35, 35])
    scenarios = []
    for k in range(3):
        table = Table(["claim", "measured", "verdict"],
                      [[f"claim_{k}_{i}", Cell(f"{1.5 + i:.3f}", num=True),
                        Cell("FAIL" if i == 1 else "PASS", FAIL if i == 1 else PASS)] for i in range(6)],
                      f"Verdicts of scenario {k}.")
        scenarios.append(Section(f"scenario-{k}", [f"Scenario {k}'s description. {HOSTILE}",
                                                   DocFigure(half, f"Key figure {k}.a", size="half", mark=fail_mark),
                                                   DocFigure(half, f"Key figure {k}.b", size="half", mark=pass_mark,
                                                             paper_figure="Fig. 4"),
                                                   DocFigure(half, f"Key figure {k}.c", size="half"),
                                                   Section("Verdicts of this scenario", [table])], css="page"))
    appendix = Section("Appendix A: further figures", ["Other figures."] + [
        Section(f"scenario-{k}", [DocFigure(full, f"Further figure {k}.{i}") for i in range(2)]) for k in range(3)],
        css="appendix")
    long_rows = [[f"setting.{i}", f"value-{i}"] for i in range(40)]
    extension = Section("Extension", ["Long text. " * 200, BulletList(["one", HOSTILE]),
                                      Table(["setting", "value"], long_rows, "Long table.", in_print=False),
                                      Section("Sub part", ["x"]), Section("Other part", ["y"])])
    return Document(f"PDF test {HOSTILE}", ["An intro."],
                    [BannerLine("overall verdict", "FAIL — 1 gating FAIL", FAIL, details=["beta-pulse: beta_peak_deg"]),
                     BannerLine("paper claims", "8/9 PASS", WARN, "gating")],
                    [Section("Scenarios", ["One page per scenario."] + scenarios), extension, appendix],
                    generated, front=[matrix, "What did not pass:", BulletList(["beta_peak_deg 7.25 deg"])])


def _pdf(tmp_path, doc=None, name="r"):
    from reports.render import render_document
    html, path = render_document(doc or _document(), tmp_path / name)
    assert path is not None and html.exists()
    return path


def _text(page) -> str:
    return page.extract_text().replace(pdf.ZWSP, "")


def _outline(reader):
    """(depth, title, 0-based page, open) of every outline entry in order."""
    out = []

    def walk(items, depth):
        for item in items:
            if isinstance(item, list):
                walk(item, depth + 1)
            else:
                out.append((depth, item.title, reader.get_destination_page_number(item), int(item.get("/Count", 0))))
    walk(reader.outline, 0)
    return out


def test_the_same_document_gives_the_same_bytes_and_its_generated_time_is_the_pdfs_date(tmp_path):
    a, b = _pdf(tmp_path, name="a"), _pdf(tmp_path, name="b")  # other folders, other temporary figure files
    assert a.read_bytes() == b.read_bytes()
    reader = PdfReader(str(a))
    assert reader.metadata["/CreationDate"].startswith("D:20261218034000")
    assert reader.metadata["/Title"] == f"PDF test {HOSTILE}"
    undated = PdfReader(str(_pdf(tmp_path, _document(generated="TEST"), "c")))
    assert "/CreationDate" not in undated.metadata
    assert pdf.pdf_date("not a date") is None and pdf.pdf_date("2026-01-02 03:04")["minute"] == 4


def test_the_outline_holds_every_heading_and_only_the_appendices_start_closed(tmp_path):
    reader = PdfReader(str(_pdf(tmp_path)))
    outline = _outline(reader)
    expected = ["1 Scenarios", "1.1 scenario-0", "1.1.1 Verdicts of this scenario", "1.2 scenario-1",
                "1.2.1 Verdicts of this scenario", "1.3 scenario-2", "1.3.1 Verdicts of this scenario",
                "2 Extension", "2.1 Sub part", "2.2 Other part", "3 Appendix A: further figures",
                "3.1 scenario-0", "3.2 scenario-1", "3.3 scenario-2"]
    assert [t for _, t, _, _ in outline] == expected
    assert [d for d, _, _, _ in outline] == [0, 1, 2, 1, 2, 1, 2, 0, 1, 1, 0, 1, 1, 1]
    top = {t: count for d, t, _, count in outline if d == 0}
    assert top == {"1 Scenarios": 3, "2 Extension": 2, "3 Appendix A: further figures": -3}  # open, open, closed
    nested = [count for d, _, _, count in outline if d == 1 and count]
    assert nested and all(c < 0 for c in nested)  # Typst's own: an entry's children closed
    pages = [_text(p) for p in reader.pages]
    for depth, title, page, _ in outline:
        assert title in pages[page], title
    # every top-level section and every scenario page (css "page") starts a page: its heading first on it
    for title in ("1 Scenarios", "1.1 scenario-0", "1.2 scenario-1", "1.3 scenario-2", "2 Extension",
                  "3 Appendix A: further figures"):
        page = next(p for _, t, p, _ in outline if t == title)
        assert pages[page].startswith(title), (title, pages[page][:80])
    assert not pages[next(p for _, t, p, _ in outline if t == "2.2 Other part")].startswith("2.2 Other part")


def test_every_page_has_its_footer_and_the_contents_page_numbers_and_links_go_to_the_headings(tmp_path):
    reader = PdfReader(str(_pdf(tmp_path)))
    pages = [_text(p) for p in reader.pages]
    n = len(pages)
    assert n >= 8
    for k, text in enumerate(pages, 1):
        assert text.rstrip().endswith(f"page {k} of {n}"), text[-80:]
        assert f"PDF test {HOSTILE}" in text  # the title, left
    assert all(p.mediabox.width == pytest.approx(595.28, abs=0.1) and p.mediabox.height == pytest.approx(841.89, abs=0.1)
               for p in reader.pages)  # A4
    outline = {t: p for _, t, p, _ in _outline(reader)}
    front = "\n".join(pages[:2])
    contents = front[front.index("Contents"):]
    for title in ("1 Scenarios", "1.1 scenario-0", "1.3 scenario-2", "2 Extension", "2.2 Other part",
                  "3 Appendix A: further figures", "3.2 scenario-1"):
        line = next(line for line in contents.splitlines() if line.startswith(title + " "))
        assert line.rstrip().endswith(f". {outline[title] + 1}"), line  # leader dots, then its page
    assert "1.1.1 Verdicts" not in contents  # the contents go two levels deep, the outline all
    # the contents' entries are links to their headings' pages
    index = {p.indirect_reference.idnum: k for k, p in enumerate(reader.pages)}
    targets = []
    for page in reader.pages[:2]:
        for annot in page.get("/Annots") or []:
            a = annot.get_object()
            dest = a.get("/Dest") or a["/A"].get("/D")
            if isinstance(dest, str) or not isinstance(dest, list):
                dest = reader.named_destinations[str(dest)] if not isinstance(dest, list) else dest
                targets.append(reader.get_destination_page_number(dest))
            else:
                targets.append(index[dest[0].idnum])
    assert len(targets) == 11 and sorted(set(targets)) == sorted({outline[t] for t in outline if t.count(".") < 2})


def _images(page):
    """(x, y, width, height) in points of every image drawn on a page: an image XObject of the page's, or a
    form XObject holding one (a figure handed to Typst as a one-page PDF, reports.pdf_images: its box scaled)."""
    found = []
    xobjects = page["/Resources"].get("/XObject") or {}

    def visit(op, args, cm, tm):
        if op == b"Do" and args[0] in xobjects:  # not the Do inside a form (its own resources' names)
            x = xobjects[args[0]].get_object()
            w, h = (1.0, 1.0) if x["/Subtype"] == "/Image" else [float(x["/BBox"][k + 2]) - float(x["/BBox"][k])
                                                                   for k in (0, 1)]
            found.append(tuple(round(float(v), 1) for v in (cm[4], cm[5], cm[0] * w, cm[3] * h)))
    page.extract_text(visitor_operand_before=visit)
    return found


def test_half_figures_go_two_to_a_row_and_each_figure_is_its_png(tmp_path):
    doc = _document()
    data = pdf.document_data(doc, tmp_path / "data") if (tmp_path / "data").mkdir() is None else None
    page = data["sections"][0]["blocks"][1]["blocks"]
    assert [b["k"] for b in page] == ["p", "row", "row", "section"]
    assert [len(b["figures"]) for b in page[1:3]] == [2, 1]
    src = page[1]["figures"][0]["src"]
    png = base64.b64decode(doc.sections[0].blocks[1].blocks[1].png_b64)
    assert (tmp_path / "data" / src).read_bytes() == pdf_images.png_as_pdf(png)  # its pixels as the PNG has them
    reader = PdfReader(str(_pdf(tmp_path)))
    scenario = next(p for p in reader.pages if _text(p).startswith("1.1 scenario-0"))
    (a, b, c) = _images(scenario)
    # the first two side by side (their marks' heights differ: tops within a figure's height), the third below
    assert abs(a[1] - b[1]) < 0.2 * a[3] and a[0] < b[0] and c[1] + c[3] < min(a[1], b[1]) and c[0] == a[0]
    assert a[2] == pytest.approx(0.493 * pdf.CONTENT_WIDTH_PT, abs=1.5) and a[2] == b[2] == c[2]
    appendix = [i for p in reader.pages if "Further figure" in _text(p) for i in _images(p)]
    # a full figure at its 96-per-inch size (6 in at 100 dpi: 600 px, 450 pt), within the page's width
    assert len(appendix) == 6 and all(i[2] == pytest.approx(450.0, abs=0.5) for i in appendix)
    assert sum(len(_images(p)) for p in reader.pages) == 15


def test_marks_cells_and_numbers_keep_their_colours_weights_and_fonts(tmp_path):
    path = _pdf(tmp_path)
    reader = PdfReader(str(path))
    text = " ".join(" ".join(_text(p) for p in reader.pages).split())
    for s in ("✗ FAIL (gating): 1/2 verdicts judged on this figure pass", "beta_peak_deg 7.25 deg, needs <= 6",
              "✓ PASS: all 3 verdicts", "Figure 2. Paper Fig. 4: Key figure 0.b", "Table 2. Verdicts of scenario 0.",
              "overall verdict: FAIL — 1 gating FAIL", "(gating)", "generated 2026-12-18 03:40"):
        assert s in text, s
    fonts = set()
    for page in reader.pages:
        for font in (page["/Resources"].get("/Font") or {}).values():
            fonts.add(str(font.get_object()["/BaseFont"]).split("+")[-1])
    assert fonts == {"DejaVuSans", "DejaVuSans-Bold", "DejaVuSansMono"}, fonts  # numbers in mono, FAIL in bold
    if shutil.which("pdftoppm"):
        subprocess.run(["pdftoppm", "-r", "40", "-png", "-f", "1", "-l", "5", str(path), str(tmp_path / "p")],
                       check=True)
        colours = set()
        for png in tmp_path.glob("p-*.png"):
            colours |= {tuple(c) for c in np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3)}
        for name, rgb in (("pass", (0xd9, 0xf2, 0xd9)), ("fail", (0xf8, 0xd7, 0xd7)), ("warn", (0xff, 0xf3, 0xcd))):
            assert rgb in colours, name


def test_text_is_typeset_as_text_never_as_markup(tmp_path):
    path = _pdf(tmp_path)
    html = (path.parent / "report.html").read_text()
    assert "value-39" in html and "Not printed" not in html  # the HTML: every row, no note
    reader = PdfReader(str(path))
    text = " ".join(" ".join(_text(p) for p in reader.pages).split())
    assert text.count(HOSTILE) >= 4  # title (and each footer), a paragraph, a list item
    assert "Not printed: 40 rows of 2 columns (setting, value), in the HTML report." in text
    assert "Table 5. Long table." in text and "value-" not in text


def test_a_failed_typesetting_says_what_failed_and_keeps_the_html(tmp_path, monkeypatch, capsys):
    from reports.render import render_document
    broken = tmp_path / "broken.typ"
    broken.write_text('#let d = json("document.json")\n#d.no_such_key\n')
    monkeypatch.setattr(pdf, "TEMPLATE", broken)
    html, path = render_document(_document(), tmp_path / "r")
    assert path is None and html.exists() and "beta_peak_deg" in html.read_text()
    assert not (tmp_path / "r" / "report.pdf").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("report: PDF not written (Typst could not typeset the PDF: ")
    assert "no_such_key" in err[0] and err[0].endswith("; report.html is written")
    with pytest.raises(pdf.PdfError, match="not a PNG"):
        pdf.document_data(Document("t", sections=[Section("s", [DocFigure(base64.b64encode(b"GIF89a").decode(), "x")])]),
                          tmp_path)


def test_an_outline_not_where_typst_puts_it_is_left_as_it_is():
    assert pdf.open_outline(b"%PDF-1.7\nno outline here", [True]) == b"%PDF-1.7\nno outline here"
    body = (b"1 0 obj\n<</Type/Catalog/Outlines 2 0 R>>\nendobj\n2 0 obj\n<</Type/Outlines/First 3 0 R/Count 2>>\n"
            b"endobj\n3 0 obj\n<</Parent 2 0 R/Next 4 0 R/First 5 0 R/Count -2/Title(a)>>\nendobj\n"
            b"4 0 obj\n<</Parent 2 0 R/First 6 0 R/Count -1/Title(b)>>\nendobj\n")
    opened = pdf.open_outline(body, [True, False])
    assert len(opened) == len(body) and b"/Count  2/Title(a)" in opened and b"/Count -1/Title(b)" in opened


def test_long_words_in_cells_can_break_and_nothing_else_changes():
    assert pdf._cell_text("hq_roll_performance_level 2 level") == "hq_\u200broll_\u200bperformance_\u200blevel 2 level"
    assert pdf._cell_text("disk_margin 1.85 | 1.92 dB") == "disk_margin 1.85 | 1.92 dB"  # short words as they are
    assert pdf._cell_text("vv-roll-rudder-failure+linearization=frozen") == \
        "vv-roll-rudder-failure+\u200blinearization=\u200bfrozen"
    assert pdf._cell_text(12.5) == "12.5"


def test_a_png_s_printed_width_comes_from_its_pixels():
    png = base64.b64decode(_png(2.0, 1.0))
    assert pdf._png_width_px(png) == 200
    buf = io.BytesIO()
    Image.new("RGB", (3, 2)).save(buf, format="png")
    assert pdf._png_width_px(buf.getvalue()) == 3


TINY_PNG = "iVBORw0KGgoAAAANSUhEUgAAAAQAAAACCAIAAADwyuo0AAAAEklEQVR4nGPkOiHHAANMDEgAABa6APR6nSzyAAAAAElFTkSuQmCC"


def test_the_html_is_the_bytes_it_was_before_the_pdf_moved_to_typst():
    """render_html of a Document with every kind of block (a matrix with widths, a condensed and a not-printed
    table, marked half and full figures, nested page and appendix sections, lists, a banner): the SHA-256 of
    main b0e9aba's HTML (WeasyPrint's time, its print branches in the same template)."""
    import hashlib
    from reports.render import render_html
    doc = _document(png=TINY_PNG)
    table = doc.sections[0].blocks[1].blocks[-1].blocks[0]
    table.printed = Table(["claim"], [["claim_0_1"]], note="Folded: the others.")
    html = render_html(doc)
    assert 'class="matrix fixed"' in html and "Condensed in print" not in html and "value-39" in html
    assert hashlib.sha256(html.encode()).hexdigest() == HTML_SHA256


HTML_SHA256 = "7f4a61db364850664f8d995fab9ce2e9a4e076c1f8bdbdd8a382c00e96bc16ed"  # main b0e9aba's render_html


def test_a_heading_is_never_last_on_its_page_and_a_row_never_splits(tmp_path):
    """Headings are kept with what follows and table rows stay whole: a section of paragraphs that fill a page
    almost to its foot, then a heading; a table whose 30-line rows cannot all fit on one page."""
    tall = [[f"row {r}", "\n".join(f"r{r} line {i}" for i in range(30))] for r in range(4)]
    block = Table(["a"], [["\n".join(f"block line {i}" for i in range(12))]])  # one row 12 lines tall
    subs = [Section(f"Part {k}", ["Filler text to push the next heading down the page. " * (6 + 7 * k), block])
            for k in range(16)]  # the headings fall at every height of a page, one just above its foot
    doc = Document("Breaks", sections=[Section("Headings", subs), Section("Rows", [Table(["row", "lines"], tall)])])
    reader = PdfReader(str(_pdf(tmp_path, doc)))
    pages = [_text(p) for p in reader.pages]
    for _, title, page, _ in _outline(reader):
        after = pages[page].split(title, 1)[1]
        assert "Filler text" in after or "line 0" in after, (title, after[-120:])  # not alone at the page's end
    for r in range(4):
        holding = [k for k, text in enumerate(pages) if f"r{r} line " in text]
        assert len(holding) == 1, (r, holding)  # each row's 30 lines on one page
    assert len({k for r in range(4) for k, text in enumerate(pages) if f"r{r} line " in text}) >= 2


def test_the_pdf_is_typeset_while_the_html_is_rendered_and_the_bytes_are_the_same(tmp_path, monkeypatch):
    """render_document: Typst compiles in a thread (reports.pdf.Typesetting) while the HTML is rendered; the
    PDF's bytes are typeset()'s, with or without Typst warmed up first (reports.pdf.warm_up)."""
    import threading

    from reports import render
    doc = _document()
    alone = pdf.typeset(_document())
    seen = {}
    real_compile, real_html = pdf._compile, render.render_html
    started, html_done = threading.Event(), threading.Event()

    def compile_(folder):
        seen["compile_thread"] = threading.current_thread() is not threading.main_thread()
        started.set()
        html_done.wait(30)  # typesets only once the HTML is rendered: the two overlap
        seen["html_first"] = html_done.is_set()
        return real_compile(folder)

    def html(d):
        assert started.wait(30)  # the PDF's compile has started before the HTML is rendered
        out = real_html(d)
        html_done.set()
        return out
    monkeypatch.setattr(pdf, "_compile", compile_)
    monkeypatch.setattr(render, "render_html", html)
    out_html, out_pdf = render.render_document(doc, tmp_path / "r")
    assert seen == {"compile_thread": True, "html_first": True}
    assert out_pdf.read_bytes() == alone and out_html.read_text(encoding="utf-8") == real_html(_document())
    monkeypatch.undo()
    pdf.warm_up()
    assert pdf.typeset(_document()) == alone


def test_typst_missing_or_failing_in_the_thread_is_said_once_and_the_html_kept(tmp_path, monkeypatch, capsys):
    from reports.render import render_document

    folders = []

    def no_typst(folder):
        folders.append(folder)
        raise ImportError("No module named 'typst'")
    monkeypatch.setattr(pdf, "_compile", no_typst)
    html, path = render_document(_document(), tmp_path / "r")
    assert path is None and html.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["report: PDF not written (No module named 'typst'); report.html is written"]
    assert len(folders) == 1 and folders[0].name.startswith("vvroll-pdf-") and not folders[0].exists()  # removed
