#import "../common.typ": section-heading, blocks, verdict-fill
#let render(s, doc) = {
  section-heading(s)
  let c = s.data.counts
  align(center, block(
    fill: verdict-fill(s.data.verdict), inset: 10pt, radius: 3pt, width: 70%,
    align(center)[
      #text(size: 9pt)[Overall verdict] \
      #text(size: 20pt, weight: "bold", s.data.verdict) \
      #text(size: 9pt)[#c.PASS passed #sym.dot.c #c.FAIL failed #sym.dot.c #c.OPEN open #sym.dot.c #c.FLAGGED flagged]
    ],
  ))
  blocks(s)
}
