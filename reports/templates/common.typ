// Shared layout of every section part: headings by document part, and the generic blocks of the document model
// (paragraph, heading, table, figure, listing). A section part imports this and calls `section-heading` and
// `blocks`; only custom pages (cover, summary sheet) lay out more than that.

#let mono-font = "DejaVu Sans Mono"
#let pass-fill = rgb("#cdebd0")
#let fail-fill = rgb("#f5c6c6")
#let open-fill = rgb("#fbe7b0")
#let head-fill = luma(222)

#let flag-fill = rgb("#f9d3a5")
#let verdict-fill(v) = if v == "PASS" { pass-fill } else if v == "FAIL" { fail-fill } else if v == "OPEN" { open-fill } else if v == "FLAGGED" { flag-fill } else { none }

// Heat-map colour of a correlation in [-1, 1]: blue for positive, red for negative, white at zero.
#let shade-fill(v) = if v == none { none } else if v >= 0 {
  rgb("#2f6db5").lighten(100% - calc.min(calc.abs(v), 1.0) * 75%)
} else {
  rgb("#c0392b").lighten(100% - calc.min(calc.abs(v), 1.0) * 75%)
}

// Text is set as given: no zero-width or soft characters are inserted into digests, numbers or paths, so what
// is copied from the text layer is what the result folders hold (a digest copied from the PDF verifies). Paths
// break after "/" by the line-breaking rules; tables give digests a column they fit in. An identifier may break
// after each "_": its pieces are set as boxes, between which a line may break, and a box adds no character to
// the text layer.
#let breakable(s) = if s.contains("_") {
  let parts = s.split("_")
  parts.enumerate().map(((i, p)) => if i + 1 < parts.len() { box(p + "_") } else { box(p) }).join()
} else { s }

#let heading-numbering(part) = if part == "body" { "1.1" } else if part == "appendix" { "A.1" } else { none }

// Level-1 heading of a section; each section starts on a new page.
#let section-heading(s) = {
  pagebreak(weak: true)
  if s.part == "appendix" {
    heading(level: 1, numbering: "A.1", supplement: [Appendix], [#s.title])
  } else {
    heading(level: 1, numbering: heading-numbering(s.part), [#s.title])
  }
}

#let size-of(b) = if b.size == "tiny" { 6.5pt } else if b.size == "small" { 7.8pt } else { 9pt }

// A cell's first line is its value; further lines are notes, set smaller and grey.
#let cell-text(b, x, c) = {
  let lines = c.split("\n")
  let first = if b.mono.contains(x) { text(font: mono-font, size: 0.9em, breakable(lines.at(0))) } else { breakable(lines.at(0)) }
  if lines.len() == 1 { first } else {
    first
    for note in lines.slice(1) { linebreak(); text(size: 0.85em, fill: luma(85), breakable(note)) }
  }
}

#let render-table(b) = {
  let n = b.columns.len()
  let widths = if b.widths == none { (auto,) * n } else { b.widths.map(w => w * 1fr) }
  let aligns = if b.align == none { (left,) * n } else { b.align.map(a => if a == "right" { right } else if a == "center" { center } else { left }) }
  let fill-at(x, y) = {
    if y == 0 { return head-fill }
    let row = b.rows.at(y - 1)
    if b.verdict_column != none and x == b.verdict_column {
      let f = verdict-fill(row.at(x))
      if f != none { return f }
    }
    if b.shades != none { return shade-fill(b.shades.at(y - 1).at(x)) }
    if calc.even(y) { luma(246) } else { none }
  }
  figure(
    kind: table,
    caption: [#b.caption],
    text(size: size-of(b), table(
      columns: widths,
      rows: if b.row_height == none { auto } else { (auto, b.row_height * 1pt) },
      inset: (x: 3.5pt, y: 3pt),
      stroke: 0.4pt + luma(150),
      align: (x, y) => aligns.at(x) + horizon,
      fill: fill-at,
      table.header(..b.columns.map(c => text(weight: "bold", c))),
      ..b.rows.enumerate().map(((y, row)) => row.enumerate().map(((x, c)) => {
        let body = cell-text(b, x, c)
        if b.verdict_column != none and x == b.verdict_column and verdict-fill(c) != none { strong(body) } else { body }
      })).flatten(),
    )),
  )
}

#let render-figure(b) = figure(image(b.source, width: eval(b.width)), caption: [#b.caption])

#let render-listing(b) = {
  if b.title != "" { block(above: 1em, below: 0.4em, strong(b.title)) }
  block(width: 100%, fill: luma(245), stroke: 0.4pt + luma(200), inset: 6pt, breakable: true,
    text(size: 6.5pt, raw(b.text, block: true)))
}

#let render-block(b, part) = {
  if b.type == "paragraph" { par(justify: true)[#b.text] }
  else if b.type == "heading" { heading(level: b.level, numbering: heading-numbering(part), [#b.text]) }
  else if b.type == "table" { render-table(b) }
  else if b.type == "figure" { render-figure(b) }
  else if b.type == "listing" { render-listing(b) }
  else { panic("unknown block type " + b.type) }
}

#let blocks(s) = for b in s.blocks { render-block(b, s.part) }

// The usual section: its heading and its blocks.
#let plain-section(s) = {
  section-heading(s)
  blocks(s)
}
