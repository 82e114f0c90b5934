// Cover page: title, document number, revision, date, programme, item.
#let render(s, doc) = {
  let d = s.data
  v(3cm)
  align(center, text(size: 11pt, fill: luma(70), upper(d.programme)))
  v(1cm)
  align(center, text(size: 22pt, weight: "bold", d.title))
  v(2cm)
  align(center, block(width: 75%, table(
    columns: (1fr, 1.4fr),
    inset: 7pt,
    stroke: 0.5pt + luma(140),
    fill: (x, y) => if x == 0 { luma(232) },
    [Document number], [#d.doc_number],
    [Revision], [#d.revision],
    [Date], [#d.date],
    [Programme], [#d.programme],
    [Item part number], [#d.part_number],
    [Item serial number], [#d.serial_number],
    [Results covered], [#d.kinds.join(", ")],
    [Data source], [#d.data_source],
  )))
  if d.draft {
    v(0.8cm)
    align(center, text(size: 16pt, weight: "bold", fill: rgb("#b03030"))[DRAFT: no document number given])
  }
  v(1fr)
  align(center, text(size: 9pt, fill: luma(70))[#d.classification. Produced by the EHSA workbench from the
  result folders identified in this document; the result manifests are attached to this PDF/A-3b file.])
}
