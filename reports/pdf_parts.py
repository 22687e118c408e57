"""The report's PDF laid out in pieces by parallel processes, then joined (pypdf): the same pages.

Why pieces are exact: every top-level section starts a new page (the template's ``h2 { break-before:
page }``), so laying a top-level section out alone gives the same pages as laying it out inside the
whole document. What the pieces cannot know, the join puts back:

- the running footer ("page X of Y", the title): each piece is laid out without it; one more WeasyPrint
  document of N empty pages with the template's own ``@page`` rules draws the N footers, and each is
  laid over its page as a form XObject (the page's own drawing untouched, wrapped in q/Q);
- the table of contents' page numbers (``target-counter(attr(href), page)``): the front piece (title,
  banner, contents) is laid out last, with each entry's number written in (``attr(data-page)`` in
  place of the target-counter; a first layout with placeholders gives its own page count);
- links to another piece: a piece keeps them (WeasyPrint drops a link whose anchor it does not
  have, so the piece gets a stand-in anchor) and the joined file's named destinations (``/Dests``,
  what the links name) are rebuilt from every piece's real anchors;
- the outline (bookmarks): rebuilt from every piece's headings with WeasyPrint's own tree builder.

A top-level section whose parts each start a page (``section.page``: the scenario pages) is cut into
those parts (:func:`page_pieces`), so that the longest section (the scenarios: ~half the PDF's CPU)
is shared out too. Pieces go to ``workers`` processes longest first (reports.pool), several per process
when there are more sections than processes (a process lays its sections out as one document; their
pages are taken back apart at each section's first page). ``write_pdf_parts`` returns None when the
document has no top-level sections to split, when a check fails (the front piece's page count
moved) or with a WeasyPrint older than the one this was checked against (70); the caller then lays the
document out whole. Needs pypdf (a dependency).
"""

from __future__ import annotations

import io
import os
import re
import time
from types import SimpleNamespace

from reports import pool

PX_TO_PT = 0.75  # WeasyPrint: 72 PDF points per 96 CSS pixels
NO_FOOTER = "<style>@page { @bottom-right { content: none } @bottom-left { content: none } }</style>"
TOC_NUMBERS = '<style>@media print { nav.toc a::after { content: leader(".") " " attr(data-page); } }</style>'
_TOC_LINK = re.compile(r'(<nav class="toc">.*?</nav>)', re.S)
_HREF = re.compile(r'<a href="#([^"]+)">')
_IMG = re.compile(r"<img\b")
_CELL = re.compile(r"<t[dh]\b")
_TAG = re.compile(r"<[^>]*>")
_SECTION_TAG = re.compile(r'<section id="([^"]*)"( class="page")?|</section>')


def split(html: str) -> tuple[str, str, list[str], str] | None:
    """(head up to <body>, front matter, [top-level <section> ...], tail) or None without sections."""
    body = html.find("<body>")
    end = html.rfind("</body>")
    if body < 0 or end < 0:
        return None
    body += len("<body>")
    depth, starts, ends = 0, [], []
    for m in re.finditer(r"<section\b|</section>", html[body:end]):
        if m.group() == "</section>":
            depth -= 1
            if depth == 0:
                ends.append(body + m.end())
        else:
            if depth == 0:
                starts.append(body + m.start())
            depth += 1
    if not starts or len(starts) != len(ends) or html[ends[-1]:end].strip():
        return None
    gaps = [html[e:s] for e, s in zip(ends, starts[1:])]
    if any(g.strip() for g in gaps):  # something between sections: not ours to split
        return None
    return html[:body], html[body:starts[0]], [html[s:e] for s, e in zip(starts, ends)], html[end:]


def page_pieces(section: str) -> list[tuple[str, str]]:
    """A top-level section as pieces that each start a page: [(html, the id at its start)]. Cut before
    each child section of class "page" (the template's ``section.page > h3 { break-before: page }``);
    a later piece is wrapped in the section's own tag without its id (the section has no box of its
    own: no margin, border or padding), so each piece lays out alone as it does in place. A section
    without such children: one piece."""
    opening = re.match(r'<section\b[^>]*>', section).group()
    own = re.match(r'<section id="([^"]*)"', opening).group(1)
    inner = section[len(opening):-len("</section>")]
    depth, cuts = 0, []
    for m in _SECTION_TAG.finditer(inner):
        if m.group() == "</section>":
            depth -= 1
            continue
        if depth == 0 and m.group(2):
            cuts.append((m.start(), m.group(1)))
        depth += 1
    if not cuts or not inner[:cuts[0][0]].strip():
        cuts = cuts[1:]  # nothing before the first page-starting child: it stays with the section's head
    if not cuts:
        return [(section, own)]
    bare = re.sub(r'\sid="[^"]*"', "", opening, count=1)
    starts = [0] + [at for at, _ in cuts]
    ends = [at for at, _ in cuts] + [len(inner)]
    return [((opening if k == 0 else bare) + inner[a:b] + "</section>", own if k == 0 else cuts[k - 1][1])
            for k, (a, b) in enumerate(zip(starts, ends))]


def _with_style(head: str, *styles: str) -> str:
    i = head.rfind("</head>")
    return head[:i] + "".join(styles) + head[i:]


def _cost(section: str) -> float:
    """Layout and drawing CPU, estimated in ms: ~0.74 ms a table cell, ~10 ms a figure (image, mark, caption),
    ~29 us a character of text (the tags left out). Fitted (non-negative least squares) on validate's 42-run
    report, each of its 25 pieces laid out alone, WeasyPrint 70, half figures in rows: its two bins come out
    7.84 / 7.80 s (7.91 / 7.37 s in a second measurement) where the estimate before (3 ms a cell, 57 ms a
    figure, 5 us a character of HTML, fitted when the appendix's figures cost ~4 times more) gave 8.29 / 7.35
    (8.32 / 6.96): the longer bin is the PDF's critical path."""
    return (0.74 * len(_CELL.findall(section)) + 10.0 * len(_IMG.findall(section))
            + 0.029 * len(_TAG.sub("", section)))


def _bins(sections: list[str], workers: int) -> list[list[int]]:
    """Sections to processes, longest first onto the least loaded; each bin in document order."""
    loads = [[0.0, []] for _ in range(min(workers, len(sections)))]
    for i in sorted(range(len(sections)), key=lambda i: -_cost(sections[i])):
        least = min(loads, key=lambda b: b[0])
        least[0] += _cost(sections[i])
        least[1].append(i)
    return [sorted(b[1]) for b in loads if b[1]]


def _render(html: str, base_url: str):
    import weasyprint
    return weasyprint.HTML(string=html, base_url=base_url).render()


def _facts(doc) -> dict:
    """A laid-out piece as plain data: page count and heights, anchors and headings (CSS px)."""
    return {"pages": len(doc.pages), "heights": [page.height for page in doc.pages],
            "anchors": [[(name, xy[0], xy[1]) for name, xy in page.anchors.items()] for page in doc.pages],
            "bookmarks": [list(page.bookmarks) for page in doc.pages]}


def _pdf(doc) -> bytes:
    own = {name for page in doc.pages for name in page.anchors}
    missing = {target for page in doc.pages for kind, target, _, _ in page.links
               if kind == "internal" and target not in own}
    if missing:  # stand-ins so the links are written; the joined file points them at the real anchors
        doc.pages[0].anchors.update({name: (0, 0, 0, 0) for name in missing})
    return doc.write_pdf()


def _lay_out(state: dict, key) -> dict:
    """A worker: lay a bin out, tell the parent its facts at once (it can then lay out the front piece
    and the footers while this process draws the PDF), then draw it."""
    _, index = key
    doc = _render(state["bins"][index], state["base_url"])
    facts = _facts(doc)
    if os.getpid() != state["parent"]:  # (a part redone in the parent after a worker died tells no one)
        state["facts"].put((index, facts))
    return {**facts, "pdf": _pdf(doc)}


def _front(head: str, front: str, tail: str, pages: dict[str, int], placeholder: str | None = None) -> str:
    """The front piece's HTML with the contents' page numbers written in (placeholder when unknown)."""
    def number(m):
        return f'{m.group(0)[:-1]} data-page="{placeholder or pages.get(m.group(1), "")}">'
    with_numbers = _TOC_LINK.sub(lambda m: _HREF.sub(number, m.group(1)), front)
    return _with_style(head, NO_FOOTER, TOC_NUMBERS) + with_numbers + tail


_PAGE_RULE = re.compile(r"@page\s*\{(?:[^{}]|\{[^{}]*\})*\}")


def stamps_html(head: str, pages: int, tail: str) -> str:
    """A document of ``pages`` empty pages drawing only the running footers: the head's own ``@page`` rules
    and nothing else of its stylesheet (a footer is a page-margin box: it inherits from the page, not from
    the body's rules), which WeasyPrint would otherwise cascade on every page (~1/3 of the footers' CPU,
    ~0.3 s for validate's ~100 pages). The whole head when it has no ``@page`` rule."""
    rules = _PAGE_RULE.findall(head)
    start = head.find("<head>")
    if not rules or start < 0:
        own = head
    else:
        charset = re.search(r"<meta charset=[^>]*>", head)
        own = head[:start + len("<head>")] + (charset.group() if charset else "") + \
            "<style>" + "".join(rules) + "</style></head><body>"
    return own + "<div></div>" + '<div style="break-before: page"></div>' * (pages - 1) + tail


def _ending(parts, ids, bins, facts: list[dict], front_pages: int, base_url: str) -> dict | None:
    """Once every bin's layout is known: the page order, the anchors' places, the front piece (with its
    page numbers) and the footers; None if a check fails."""
    head, front, _, tail = parts
    where = {}  # section -> (bin, first page, last page + 1)
    for k, b in enumerate(bins):
        firsts = []
        for i in b:
            page = next((p for p, anchors in enumerate(facts[k]["anchors"]) if any(a[0] == ids[i] for a in anchors)),
                        None)
            if page is None:
                return None
            firsts.append(page)
        for n, i in enumerate(b):
            where[i] = (k, firsts[n], firsts[n + 1] if n + 1 < len(b) else facts[k]["pages"])
    order = [(k, p) for i in range(len(ids)) for k, first, stop in [where[i]] for p in range(first, stop)]
    page_no = {kp: front_pages + n for n, kp in enumerate(order)}  # 0-based in the joined file
    anchor_at = {}
    for k, p in order:
        for name, x, y in facts[k]["anchors"][p]:
            anchor_at.setdefault(name, (page_no[(k, p)], x, y, facts[k]["heights"][p]))
    front_doc = _render(_front(head, front, tail, {n: a[0] + 1 for n, a in anchor_at.items()}), base_url)
    if len(front_doc.pages) != front_pages:
        return None
    front_piece = {**_facts(front_doc), "pdf": _pdf(front_doc)}
    for p in range(front_pages):
        for name, x, y in front_piece["anchors"][p]:
            anchor_at.setdefault(name, (p, x, y, front_piece["heights"][p]))
    total = front_pages + len(order)
    stamps = _render(stamps_html(head, total, tail), base_url)
    if len(stamps.pages) != total:
        return None
    return {"order": order, "anchor_at": anchor_at, "front": front_piece, "stamps": stamps.write_pdf()}


def write_pdf_parts(html: str, pdf_path, base_url: str, workers: int) -> bool:
    """Lay ``html`` out in parallel pieces and write the joined PDF; False (nothing written) when the
    document cannot be split or a check fails."""
    import multiprocessing
    import queue
    import weasyprint
    if int(weasyprint.__version__.split(".")[0]) < 70:  # the Page/Document API used here, as checked
        return False
    parts = split(html)
    if parts is None:
        return False
    head, front, tops, tail = parts
    pieces = [piece for top in tops for piece in page_pieces(top)]
    sections, ids = [p[0] for p in pieces], [p[1] for p in pieces]
    parts = (head, front, sections, tail)
    bins = _bins(sections, workers)
    state = {"base_url": base_url, "parent": os.getpid(), "facts": multiprocessing.get_context("fork").SimpleQueue()
             if "fork" in multiprocessing.get_all_start_methods() else queue.SimpleQueue(),
             "bins": [_with_style(head, NO_FOOTER) + "".join(sections[i] for i in b) + tail for b in bins]}
    ending = {}

    def meanwhile(finished):
        """This process, while the workers lay out and draw: the front piece's page count, then, as
        soon as every bin's layout is known, the front piece with its numbers and the footers."""
        ending["front_pages"] = len(_render(_front(head, front, tail, {}, "000"), base_url).pages)
        got = {}
        while len(got) < len(bins):
            if state["facts"].empty():
                if finished():  # a worker died before telling: what it owes is computed after
                    return
                time.sleep(0.02)
                continue
            index, facts = state["facts"].get()
            got[index] = facts
        ending["plan"] = _ending(parts, ids, bins, [got[k] for k in range(len(bins))], ending["front_pages"],
                                 base_url)
    keys = [("bin", k) for k in range(len(bins))]
    cost = {("bin", k): sum(_cost(sections[i]) for i in b) for k, b in enumerate(bins)}
    pieces = pool.run_ordered(_lay_out, keys, state, workers, cost=lambda key: cost[key], meanwhile=meanwhile)
    plan = ending["plan"] if "plan" in ending else _ending(parts, ids, bins, pieces, ending["front_pages"], base_url)
    if plan is None:
        return False
    _join(pdf_path, plan["front"], pieces, plan["order"], plan["anchor_at"], plan["stamps"])
    return True


def _join(pdf_path, front_piece: dict, pieces: list[dict], order: list, anchor_at: dict, stamps_pdf: bytes):
    import weasyprint
    from pypdf import PdfReader, PdfWriter
    from pypdf.generic import (ArrayObject, DecodedStreamObject, DictionaryObject, FloatObject, NameObject,
                               NumberObject, TextStringObject)
    from pypdf.generic import Fit

    writer = PdfWriter()
    front_reader = PdfReader(io.BytesIO(front_piece["pdf"]))
    readers = [PdfReader(io.BytesIO(piece["pdf"])) for piece in pieces]
    for page in front_reader.pages:
        writer.add_page(page)
    for k, p in order:
        writer.add_page(readers[k].pages[p])
    # the footers: each stamp page as a form XObject drawn over its page
    stamps = PdfReader(io.BytesIO(stamps_pdf))
    for n, (page, stamp) in enumerate(zip(writer.pages, stamps.pages)):
        form = DecodedStreamObject()
        form.set_data(stamp.get_contents().get_data())
        form.update({NameObject("/Type"): NameObject("/XObject"), NameObject("/Subtype"): NameObject("/Form"),
                     NameObject("/BBox"): ArrayObject(FloatObject(v) for v in stamp.mediabox),
                     NameObject("/Resources"): stamp["/Resources"].clone(writer)})
        form = form.flate_encode()
        name = NameObject(f"/vvrollFooter{n}")
        resources = page["/Resources"].get_object()
        if "/XObject" not in resources:
            resources[NameObject("/XObject")] = DictionaryObject()
        resources["/XObject"].get_object()[name] = writer._add_object(form)
        contents = page.get("/Contents")
        streams = list(contents.get_object()) if isinstance(contents.get_object(), ArrayObject) else [contents]
        before, after = DecodedStreamObject(), DecodedStreamObject()
        before.set_data(b"q\n")
        after.set_data(f"\nQ\nq {name} Do Q\n".encode())
        page[NameObject("/Contents")] = ArrayObject([writer._add_object(before), *streams, writer._add_object(after)])
    # named destinations: every anchor once (its first appearance), as WeasyPrint writes them
    names = ArrayObject()
    for name in sorted(anchor_at):
        page, x, y, height = anchor_at[name]
        names += [TextStringObject(name), ArrayObject([writer.pages[page].indirect_reference, NameObject("/XYZ"),
                                                       FloatObject(x * PX_TO_PT), FloatObject((height - y) * PX_TO_PT),
                                                       NumberObject(0)])]
    root = writer._root_object
    root[NameObject("/Names")] = DictionaryObject({NameObject("/Dests"): DictionaryObject(
        {NameObject("/Names"): names})})
    # the outline, nested by WeasyPrint's own rule over the pages' headings in document order
    sources = [(front_piece, p) for p in range(front_piece["pages"])] + [(pieces[k], p) for k, p in order]
    fake = SimpleNamespace(pages=[SimpleNamespace(bookmarks=piece["bookmarks"][p], height=piece["heights"][p])
                                  for piece, p in sources])
    tree = weasyprint.Document.make_bookmark_tree(fake, scale=PX_TO_PT, transform_pages=True)

    def outline(items, parent):
        for title, (page, x, y), children, state in items:
            item = writer.add_outline_item(title=title, page_number=page, parent=parent, fit=Fit.xyz(x, y, 0),
                                           is_open=state != "closed")
            outline(children, item)
    outline(tree, None)
    info = front_reader.metadata or {}
    writer.add_metadata({k: v for k, v in info.items() if k in ("/Title", "/Producer", "/Author", "/Creator")})
    with open(pdf_path, "wb") as fh:
        writer.write(fh)
