"""What a report is made of, independent of how it is rendered (reports.render does HTML + PDF).

A Document is a verdict banner, then Sections; a Section holds blocks in order: paragraphs
(str), Table, Figure, BulletList, or nested Sections. Every text field is plain user-safe
text: the renderer escapes it for HTML (Jinja2 autoescape); matplotlib text is escaped in
reports.plots. Figures and tables with a caption are numbered in document order at render
time ("Figure 3", "Table 2"); section numbers ("2.1") likewise.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Union


PASS, FAIL, WARN, INFO = "pass", "fail", "warn", ""  # css classes of cells and banner lines


@dataclass
class Cell:
    """One table cell: text, a css class (PASS/FAIL/WARN/INFO) and whether it is a number."""

    text: str
    css: str = INFO
    num: bool = False


@dataclass
class Table:
    header: list[str]
    rows: list[list[Union[Cell, str]]]
    caption: str = ""  # numbered "Table N: caption" when given
    note: str = ""  # a line under the table
    css: str = ""  # a class of the whole table ("matrix": the first page's summary)
    widths: list = field(default_factory=list)  # column widths in % of the page (empty: the layout's own)
    # False: the PDF prints the caption and a line saying where the rows are (the HTML report), not the rows:
    # for a long appendix table read on screen if at all
    in_print: bool = True
    # the table the PDF prints in its place, under the same number and caption: a condensed form (rows
    # folded, fewer columns) of a large table whose content the print also has elsewhere; its note says
    # how it was condensed, and the PDF adds where the full table is (report.html, this table's section)
    printed: "Table | None" = None

    def cells(self) -> list[list[Cell]]:
        return [[c if isinstance(c, Cell) else Cell(str(c)) for c in row] for row in self.rows]


def constant_columns_folded(table: Table) -> Table | None:
    """The table's print form without the columns in which every row has the same plain text (no PASS/FAIL/
    finding colour but a PASS one): a line under it names each with its value ("The same in every row:
    control power stock; ..."); None when no column is constant or the table has fewer than 3 rows."""
    cells = table.cells()
    if len(cells) < 3:
        return None
    same = [j for j in range(len(table.header))
            if len({(row[j].text, row[j].css) for row in cells}) == 1 and cells[0][j].css in (INFO, PASS)]
    if not same or len(same) == len(table.header):
        return None
    keep = [j for j in range(len(table.header)) if j not in same]
    note = "The same in every row: " + "; ".join(f"{table.header[j]} {cells[0][j].text}" for j in same) + "."
    return Table([table.header[j] for j in keep], [[row[j] for j in keep] for row in cells], note=note)


@dataclass
class Mark:
    """A figure's verdict mark: the worst of the verdicts judged on what the figure draws (kind: PASS,
    FAIL (gating), finding (a FAIL that does not gate), info (machine-dependent), NOT EVALUATED), its css
    class, a symbol, and one line per verdict that did not pass, with its measured value."""

    kind: str
    css: str
    symbol: str
    headline: str
    items: list[str] = field(default_factory=list)


@dataclass
class Figure:
    """A rendered plot (PNG, base64) with its caption. paper_figure: "Fig. 4" when the plot
    reproduces one of the paper's figures (its caption then says so), else "". size: "half" (drawn at
    its printed size, two to a row) or "full" (the page's width). signals: the ("history"|"modes",
    column) it draws; categories: the criteria categories it shows without a target (the margins);
    key: one of its scenario's key figures (the body's page) rather than the appendix's; mark: set by
    reports.marks from the verdicts judged on what it draws (None: nothing judged on it)."""

    png_b64: str
    caption: str
    paper_figure: str = ""
    alt: str = ""
    size: str = "full"
    signals: tuple = ()
    categories: tuple = ()
    key: bool = False
    mark: Mark | None = None
    height_in: float = 0.0  # printed height (half figures), for laying out a page


@dataclass
class BulletList:
    items: list[str]
    css: str = ""


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)
    anchor: str = ""  # assigned from the title at render time when empty
    order: int = 50  # for sections from extension builders (reports.sections): lower comes first
    css: str = ""  # "page": starts a page in print; "appendix": its outline entry starts closed

    def add(self, *blocks) -> "Section":
        self.blocks.extend(b for b in blocks if b is not None)
        return self

    def subsections(self) -> list["Section"]:
        return [b for b in self.blocks if isinstance(b, Section)]


@dataclass
class BannerLine:
    """One verdict line of the banner: a group ("paper claims"), its headline ("27/27 PASS on
    both plants"), a css class, whether it gates (--strict), and detail lines."""

    group: str
    headline: str
    css: str = INFO
    gates: str = ""
    details: list[str] = field(default_factory=list)


@dataclass
class Document:
    title: str
    intro: list[str] = field(default_factory=list)
    banner: list[BannerLine] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)
    generated: str = ""
    front: list = field(default_factory=list)  # blocks after the banner, before the contents (page 1)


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
