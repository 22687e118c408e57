"""The report's speed-ups change no pixel and no byte (reports.plots, reports.render)."""

import base64
import io

import numpy as np
import pytest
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


def _document():
    from reports.document import Cell, Document, Figure as DocFigure, Section, Table
    fig = _figure()
    png = plots.png_b64(fig)
    sections = []
    for k in range(4):  # four top-level sections for two processes: one process lays out several
        sub = [Section(f"Part {k}.{j}", [f"Text of part {k}.{j}. " * 30,
                                        Table(["a", "b"], [[Cell(f"{k}.{i}", num=True), "x" * (i % 7)]
                                                           for i in range(12 * (k + 1))], f"Table of {k}.{j}"),
                                        DocFigure(png, f"A figure in {k}.{j}")],
                       css="page" if k == 3 else "") for j in range(k + 1)]  # section 3: a page per part
        sections.append(Section(f"Section {k}", [f"Intro {k}"] + sub))
    return Document("PDF parts test", ["An intro."], [], sections, "GENERATED")


def _pdf_facts(path):
    from pypdf import PdfReader
    r = PdfReader(str(path))
    outline = []

    def walk(items, depth):
        for it in items:
            if isinstance(it, list):
                walk(it, depth + 1)
            else:
                outline.append((depth, it.title, r.get_destination_page_number(it), round(float(it.top), 1)))
    walk(r.outline, 0)
    dests = {k: (r.get_destination_page_number(v), round(float(v.left), 1), round(float(v.top), 1))
             for k, v in r.named_destinations.items()}
    links = [(i, tuple(round(float(v), 1) for v in a.get_object()["/Rect"]), str(a.get_object().get("/Dest")))
             for i, p in enumerate(r.pages) for a in p.get("/Annots") or []]
    return [p.extract_text() for p in r.pages], outline, dests, links


def test_the_pdf_laid_out_in_pieces_is_the_pdf_laid_out_whole(tmp_path):
    import shutil
    import subprocess
    pytest.importorskip("weasyprint")
    from reports.render import render_document
    _, whole = render_document(_document(), tmp_path / "whole", workers=1)
    _, parts = render_document(_document(), tmp_path / "parts", workers=2)
    if whole is None:
        pytest.skip("WeasyPrint cannot run here")
    a, b = _pdf_facts(whole), _pdf_facts(parts)
    texts = a[0]
    assert len(texts) >= 8 and any("page 3 of" in t for t in texts)  # several pages, footers, contents numbers
    assert a[0] == b[0]  # every page's text: footers "page X of Y", the contents' page numbers
    assert a[1] == b[1] and len(a[1]) >= 15  # outline: titles, nesting, pages, positions
    assert a[2] == b[2] and len(a[2]) >= 15  # named destinations
    assert a[3] == b[3] and len(a[3]) >= 15  # links (the contents' entries into the other pieces)
    # one process: the front piece and the footers are laid out after the pieces, not meanwhile
    from reports import pdf_parts
    from reports.render import images_to_files, png_data_reused, render_html
    with png_data_reused():
        assert pdf_parts.write_pdf_parts(images_to_files(render_html(_document()), tmp_path), tmp_path / "one.pdf",
                                         str(tmp_path), workers=1)
    assert _pdf_facts(tmp_path / "one.pdf") == a
    if shutil.which("pdftoppm"):
        for name, pdf in (("w", whole), ("p", parts)):
            subprocess.run(["pdftoppm", "-r", "40", "-png", str(pdf), str(tmp_path / name)], check=True)
        pages = sorted(tmp_path.glob("w-*.png"))
        assert len(pages) == len(texts)
        for page in pages:
            x = np.asarray(Image.open(page).convert("RGB"), int)
            y = np.asarray(Image.open(tmp_path / page.name.replace("w-", "p-")).convert("RGB"), int)
            assert x.shape == y.shape and int(np.abs(x - y).max()) == 0, page.name


def test_a_join_that_fails_falls_back_to_the_whole_document(tmp_path, monkeypatch, capsys):
    """A library change under the join (pypdf, WeasyPrint internals) costs the speed, not the PDF."""
    pytest.importorskip("weasyprint")
    from reports import pdf_parts
    from reports.render import render_document

    def broken(*args, **kwargs):
        raise AttributeError("'PdfWriter' object has no attribute '_add_object'")
    monkeypatch.setattr(pdf_parts, "_join", broken)
    _, pdf = render_document(_document(), tmp_path / "r", workers=2)
    if pdf is None:
        pytest.skip("WeasyPrint cannot run here")
    err = capsys.readouterr().err
    assert "PDF pieces not joined (AttributeError" in err and "laying the PDF out whole" in err
    assert len(_pdf_facts(pdf)[0]) >= 8  # the whole document's pages


def test_a_document_without_top_level_sections_is_not_split():
    from reports import pdf_parts
    assert pdf_parts.split("<html><head></head><body><p>only text</p></body></html>") is None
    head, front, secs, tail = pdf_parts.split('<html><head></head><body><h1>t</h1><section id="a"><section id="b">'
                                              '</section></section><section id="c"></section></body></html>')
    assert front == "<h1>t</h1>" and [s[:16] for s in secs] == ['<section id="a">', '<section id="c">']
    assert pdf_parts._bins(["x" * 10, "y" * 1000, "z" * 20], 2) == [[1], [0, 2]]


def test_a_section_whose_parts_start_pages_is_cut_before_each_part():
    from reports import pdf_parts
    from reports.render import render_html
    section = ('<section id="s"><h2>S</h2><p>intro</p><section id="a" class="page"><h3>A</h3>'
               '<section id="a1"><h4>A1</h4></section></section>\n<section id="b" class="page"><h3>B</h3></section>'
               '<section id="c"><h3>C</h3></section></section>')
    pieces = pdf_parts.page_pieces(section)
    assert [i for _, i in pieces] == ["s", "a", "b"]  # C does not start a page: it stays with B
    assert pieces[0][0] == '<section id="s"><h2>S</h2><p>intro</p></section>'
    assert pieces[1][0].startswith('<section><section id="a" class="page">') and "A1" in pieces[1][0]
    assert pieces[2][0].endswith('<section id="c"><h3>C</h3></section></section>')
    assert pdf_parts.page_pieces('<section id="t"><h2>T</h2><section id="u"><h3>U</h3></section></section>') == \
        [('<section id="t"><h2>T</h2><section id="u"><h3>U</h3></section></section>', "t")]
    # the test document's section 3 has four parts that start pages: five pieces (the PDF test joins them)
    _, _, tops, _ = pdf_parts.split(render_html(_document()))
    assert [len(pdf_parts.page_pieces(t)) for t in tops] == [1, 1, 1, 5]


def test_the_layout_cost_estimate_counts_cells_and_figures():
    from reports import pdf_parts
    assert pdf_parts._cost("<table><tr><td>1</td><th>2</th></tr></table>") == pytest.approx(2 * 0.74 + 2 * 0.029)
    assert pdf_parts._cost('<img src="x"><p>abc</p>') == pytest.approx(10.0 + 3 * 0.029)  # text: the tags left out


def test_the_pdf_takes_a_figures_png_data_as_it_is_the_same_image_weasyprint_would_compress():
    pytest.importorskip("weasyprint")
    from weasyprint.images import RasterImage

    from reports import render
    import zlib
    png = base64.b64decode(plots.png_b64(_figure()))
    weasyprints_own = RasterImage._get_png_data(Image.open(io.BytesIO(png)))  # recompressed at zlib's level 6
    # the figures are compressed at plots.PNG_COMPRESS_LEVEL: other deflate bytes, the same filtered scanlines,
    # so the same image in the PDF
    assert zlib.decompress(render._idat_of_rgb8_png(Image.open(io.BytesIO(png)))) == zlib.decompress(weasyprints_own)
    with render.png_data_reused():
        reused = RasterImage._get_png_data(Image.open(io.BytesIO(png)))
    assert reused == render._idat_of_rgb8_png(Image.open(io.BytesIO(png)))
    assert zlib.decompress(reused) == zlib.decompress(weasyprints_own)
    assert RasterImage._get_png_data.__name__ == "_get_png_data"  # put back
    rgba = io.BytesIO()
    Image.new("RGBA", (4, 3), (1, 2, 3, 4)).save(rgba, format="png")
    assert render._idat_of_rgb8_png(Image.open(io.BytesIO(rgba.getvalue()))) is None  # WeasyPrint's own path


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


def test_a_table_not_in_print_is_in_the_html_and_only_named_in_the_pdf(tmp_path):
    pytest.importorskip("weasyprint")
    from pypdf import PdfReader
    from reports.document import Document, Section, Table
    from reports.render import render_document
    rows = [[f"setting.{i}", f"value-{i}"] for i in range(40)]
    doc = Document("Print test", [], [], [Section("A", ["Before.", Table(["setting", "value"], rows, "Long table.",
                                                                         in_print=False),
                                                    Table(["x"], [["kept-row"]], "Short table.")])], "GEN")
    html, pdf = render_document(doc, tmp_path, workers=1)
    page = html.read_text()
    assert "value-39" in page and "Not printed" not in page  # the HTML: every row, no note
    if pdf is None:
        pytest.skip("WeasyPrint cannot run here")
    text = "\n".join(p.extract_text() for p in PdfReader(str(pdf)).pages)
    assert "Table 1. Long table." in text and "Table 2. Short table." in text and "kept-row" in text
    assert "Not printed: 40 rows of 2 columns (setting, value), in the HTML report." in text
    assert "value-" not in text


def _half_figures_document():
    from reports.document import Document, Figure as DocFigure, Section
    png = plots.png_b64(_figure())
    subs = [Section(f"Scenario {k}", [DocFigure(png, f"Figure {k}.{i}.", size="half") for i in range(n)]
                    + ([DocFigure(png, f"Wide {k}.", size="full"), DocFigure(png, f"After {k}.", size="half")]
                       if k == 1 else [])) for k, n in enumerate((3, 4, 5))]
    return Document("Rows test", [], [], [Section("Appendix", ["Intro."] + subs)], "GEN")


def test_print_puts_half_figures_two_to_a_row_and_the_screen_html_keeps_its_flow(tmp_path):
    import re
    from reports.render import render_html
    doc = _half_figures_document()
    screen, paper = render_html(doc), render_html(doc, for_print=True)
    assert "figrow" not in screen
    rows = [re.findall(r"<figcaption><b>Figure \d+\.</b> ([^<]*)</figcaption>", r)
            for r in re.findall(r'<div class="figrow">(.*?)</div>\n(?!</figure>)', paper, re.S)]
    # each run of half figures two at a time (an odd one alone); a full-width figure ends a run
    assert rows == [["Figure 0.0.", "Figure 0.1."], ["Figure 0.2."], ["Figure 1.0.", "Figure 1.1."],
                    ["Figure 1.2.", "Figure 1.3."], ["After 1."], ["Figure 2.0.", "Figure 2.1."],
                    ["Figure 2.2.", "Figure 2.3."], ["Figure 2.4."]]
    assert paper.count("<figure") == screen.count("<figure") == 14
    # the rows are the lines the inline flow made: the same pages, pixel for pixel
    pytest.importorskip("weasyprint")
    import shutil
    import subprocess
    from reports import render
    _, rows_pdf = render.render_document(doc, tmp_path / "rows", workers=1)
    if rows_pdf is None:
        pytest.skip("WeasyPrint cannot run here")
    original = render.figure_rows
    try:
        render.figure_rows = lambda blocks: blocks  # the flow as it was: no rows
        _, flow_pdf = render.render_document(_half_figures_document(), tmp_path / "flow", workers=1)
    finally:
        render.figure_rows = original
    assert _pdf_facts(rows_pdf) == _pdf_facts(flow_pdf)
    if shutil.which("pdftoppm"):
        for name, pdf in (("r", rows_pdf), ("f", flow_pdf)):
            subprocess.run(["pdftoppm", "-r", "40", "-png", str(pdf), str(tmp_path / name)], check=True)
        for page in sorted(tmp_path.glob("r-*.png")):
            x = np.asarray(Image.open(page).convert("RGB"), int)
            y = np.asarray(Image.open(tmp_path / page.name.replace("r-", "f-")).convert("RGB"), int)
            assert x.shape == y.shape and int(np.abs(x - y).max()) == 0, page.name


def test_the_pdf_is_laid_out_with_the_heap_frozen_and_few_collections(tmp_path, monkeypatch):
    import gc
    pytest.importorskip("weasyprint")
    from reports import pdf_parts, render
    seen = {}

    def write_pdf_parts(html, pdf_path, base_url, workers):
        seen.update(threshold=gc.get_threshold()[0], frozen=gc.get_freeze_count())
        return False  # then laid out whole, as when the pieces cannot be joined
    monkeypatch.setattr(pdf_parts, "write_pdf_parts", write_pdf_parts)
    before = gc.get_threshold()
    _, pdf = render.render_document(_half_figures_document(), tmp_path, workers=2)
    if pdf is None:
        pytest.skip("WeasyPrint cannot run here")
    assert seen["threshold"] == 50_000 and seen["frozen"] > 1000  # the caller's objects out of the passes
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0  # restored


def test_text_drawn_from_the_layouts_kept_is_the_same_pdf_with_fewer_layouts_made(tmp_path, monkeypatch):
    import shutil
    import subprocess
    pytest.importorskip("weasyprint")
    from weasyprint.text import line_break
    from reports import render
    made = []
    setup = line_break.Layout.setup
    monkeypatch.setattr(line_break.Layout, "setup", lambda self, style: (made.append(1), setup(self, style))[1])
    pdfs = {}
    for name in ("kept", "remade"):
        if name == "remade":
            monkeypatch.setattr(render, "pango_layouts_kept", __import__("contextlib").nullcontext)
        made.clear()
        _, pdfs[name] = render.render_document(_document(), tmp_path / name, workers=1)
        if pdfs[name] is None:
            pytest.skip("WeasyPrint cannot run here")
        pdfs[name + " layouts"] = len(made)
    assert pdfs["kept layouts"] < 0.7 * pdfs["remade layouts"]  # drawing made no layout again
    assert _pdf_facts(pdfs["kept"]) == _pdf_facts(pdfs["remade"])
    if shutil.which("pdftoppm"):
        for name in ("kept", "remade"):
            subprocess.run(["pdftoppm", "-r", "60", "-png", str(pdfs[name]), str(tmp_path / name[0])], check=True)
        for page in sorted(tmp_path.glob("k-*.png")):
            x = np.asarray(Image.open(page).convert("RGB"), int)
            y = np.asarray(Image.open(tmp_path / page.name.replace("k-", "r-")).convert("RGB"), int)
            assert x.shape == y.shape and int(np.abs(x - y).max()) == 0, page.name


def test_the_footers_are_laid_out_from_the_page_rules_alone_with_the_same_pixels(tmp_path):
    import shutil
    import subprocess
    pytest.importorskip("weasyprint")
    from reports import pdf_parts
    from reports.render import render_html
    head, _, _, tail = pdf_parts.split(render_html(_document(), for_print=True))
    own = pdf_parts.stamps_html(head, 3, tail)
    assert own.count("@page") == 1 and "table" not in own and "figure" not in own and "body {" not in own
    assert own.count('break-before: page') == 2 and 'content: "page " counter(page)' in own
    assert pdf_parts.stamps_html("<html><head><style>p {}</style></head><body>", 2, "</body></html>").startswith(
        "<html><head><style>p {}</style></head><body><div></div>")  # no @page rule: the head as it is
    whole = head + "<div></div>" + '<div style="break-before: page"></div>' * 2 + tail  # as it was laid out
    pdfs = {}
    for name, html in (("own", own), ("whole", whole)):
        doc = pdf_parts._render(html, str(tmp_path))
        assert len(doc.pages) == 3
        pdfs[name] = tmp_path / f"{name}.pdf"
        pdfs[name].write_bytes(doc.write_pdf())
    assert _pdf_facts(pdfs["own"])[0] == _pdf_facts(pdfs["whole"])[0]  # "page 2 of 3" and the title
    if shutil.which("pdftoppm"):
        for name, pdf in pdfs.items():
            subprocess.run(["pdftoppm", "-r", "72", "-png", str(pdf), str(tmp_path / name)], check=True)
        for page in sorted(tmp_path.glob("own-*.png")):
            x = np.asarray(Image.open(page).convert("RGB"), int)
            y = np.asarray(Image.open(tmp_path / page.name.replace("own-", "whole-")).convert("RGB"), int)
            assert x.shape == y.shape and int(np.abs(x - y).max()) == 0 and (x < 250).any(), page.name
