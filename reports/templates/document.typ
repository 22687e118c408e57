// The report's PDF (reports/pdf.py): a reports.document.Document read as data from document.json, the
// figures' PNGs beside it. Every text is a string from the data: shown as text, never read as markup.
// Sizes follow the HTML report's print rules (templates/document.html, @media print).
#let d = json("document.json")
#let grey = rgb("#555")
#let fills = (pass: rgb("#d9f2d9"), fail: rgb("#f8d7d7"), warn: rgb("#fff3cd"), ne: rgb("#e4ecf7"))
#let borders = (fail: rgb("#b00"), warn: rgb("#c90"))

#set document(title: d.title, date: if d.date == none { none } else { datetime(..d.date, second: 0) })
#set page(paper: "a4", margin: (top: 14mm, left: 11mm, right: 11mm, bottom: 16mm),
  footer: context text(8pt, fill: grey)[#d.title #h(1fr) page #counter(page).display() of #counter(page).final().first()])
#set text(font: "DejaVu Sans", size: 9pt, fill: rgb("#222"), lang: "en", hyphenate: false)
#set par(justify: false, spacing: 0.9em)
#set list(indent: 0.6em, spacing: 0.35em)
#set table.cell(breakable: false)  // rows are never split across pages
#let heading-sizes = (13.5pt, 10.5pt, 9pt, 8pt, 8pt)
#show heading: it => block(width: 100%, sticky: true, above: (1.2em, 1.1em, 0.9em, 0.8em, 0.8em).at(it.level - 1),
  below: (0.8em, 0.7em, 0.6em, 0.5em, 0.5em).at(it.level - 1),
  stroke: if it.level == 1 { (bottom: 1.5pt + rgb("#444")) } else { none }, inset: if it.level == 1 { (bottom: 2pt) } else { 0pt },
  text(heading-sizes.at(it.level - 1), weight: "bold", fill: rgb("#222"), it.body))
#show outline.entry: set text(fill: rgb("#124"))
#show outline.entry.where(level: 1): set block(above: 0.5em)

#let caption(body) = par(text(8.1pt, body))

#let cell(c) = {
  let (t, css, num) = c
  let body = if num { text(font: "DejaVu Sans Mono", t) } else { t }
  if css == "fail" { body = text(weight: "bold", fill: rgb("#7a0000"), body) }
  table.cell(fill: fills.at(css, default: none), align: if num { right } else { left }, body)
}

#let grid-table(g) = {
  let cols = if g.widths.len() > 0 { g.widths.map(w => w * 1%) } else { (1fr,) * g.header.len() }
  let matrix = g.css == "matrix"
  set text(size: if matrix { 5.2pt } else { 7pt })
  set par(leading: if matrix { 0.35em } else { 0.5em })
  set text(top-edge: "ascender", bottom-edge: "descender")
  table(columns: cols, stroke: 0.75pt + rgb("#bbb"),
    inset: if matrix { (x: 1.5pt, y: 0.8pt) } else { (x: 2.25pt, y: 1.5pt) },
    table.header(..g.header.map(h => table.cell(fill: rgb("#eee"), strong(h)))),
    ..g.rows.flatten().chunks(3).map(cell))
}

#let table-block(b) = {
  if b.caption != none { caption[*Table #b.n.* #b.caption] }
  if b.grid != none { grid-table(b.grid) }
  if b.note != none { caption(b.note) }
}

#let mark(m) = block(width: 100%, breakable: false, fill: fills.at(m.css, default: none), radius: 2pt,
  stroke: 0.75pt + borders.at(m.css, default: rgb("#bbb")), inset: (x: 2.25pt, y: 1.5pt), below: 2pt, {
    set text(6.5pt)
    [#strong(m.symbol) #m.headline]
    if m.items.len() > 0 { list(..m.items) }
  })

#let figure-block(f) = block(breakable: false, width: 100%, above: 0.6em, below: 1.0em, {
  if f.mark != none { mark(f.mark) }
  box(stroke: 0.75pt + rgb("#ddd"), image(f.src, width: if f.half { 100% } else { f.width * 100% }))
  v(2pt, weak: true)
  text(if f.half { 6.5pt } else { 8.1pt })[*Figure #f.n.* #if f.paper != "" [*Paper #f.paper:* ]#f.caption]
})

#let render(b) = {
  if b.k == "section" {
    if b.level == 1 or b.page { pagebreak(weak: true) }
    [#heading(level: calc.min(b.level, 5), b.title)#label(b.anchor)]
    for c in b.blocks { render(c) }
  } else if b.k == "table" { table-block(b) }
  else if b.k == "figure" { figure-block(b) }
  else if b.k == "row" {
    grid(columns: (49.3%, 49.3%), column-gutter: 1.4%, ..b.figures.map(figure-block))
  } else if b.k == "list" {
    if b.css == "not-passing" { text(7pt, list(..b.items)) } else { list(..b.items) }
  } else { par(b.text) }
}

// page 1: the title, the verdict banner, the front blocks (the matrix, what did not pass), the contents
#text(16pt, weight: "bold", d.title)#if d.generated != "" { text(7.2pt, fill: grey)[ generated #d.generated] }
#block(width: 100%, stroke: 1.5pt + rgb("#444"), radius: 4.5pt, inset: (x: 0.6em, y: 0.3em), above: 0.5em, {
  for line in d.banner {
    block(width: 100%, fill: fills.at(line.css, default: none), radius: 3pt, inset: (x: 0.6em, y: 0.35em),
      above: 0.25em, below: 0.25em, {
        strong[#line.group: #line.headline]
        if line.gates != "" { h(0.6em); text(7.6pt, fill: rgb("#444"))[(#line.gates)] }
        if line.details.len() > 0 { text(7.6pt, list(..line.details)) }
      })
  }
})
#for b in d.front { render(b) }
#for p in d.intro { par(p) }
#heading(level: 1, outlined: false, bookmarked: false, "Contents")
#outline(title: none, depth: 2, indent: 1.5em)
#for s in d.sections { render(s) }
