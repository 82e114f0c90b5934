// The report. Data comes from data.json (written by reports.render); each section is laid out by the part
// parts/<kind>.typ, which exports `render(section, doc)`.
#import "common.typ": mono-font

#let doc = json("data.json")

#set document(
  title: doc.title,
  author: doc.author,
  description: doc.subject,
  keywords: doc.keywords,
  date: datetime(year: doc.date.year, month: doc.date.month, day: doc.date.day),
)
#set text(font: "Libertinus Serif", size: 10pt, lang: "en")
#set par(leading: 0.55em)
#show raw: set text(font: mono-font)
#show heading.where(level: 1): set text(size: 14pt)
#show heading.where(level: 2): set text(size: 11.5pt)
#show heading.where(level: 3): set text(size: 10.5pt)
#show heading: set block(above: 1.2em, below: 0.7em)
#show figure: set block(breakable: true)
#show figure.where(kind: table): set figure.caption(position: top)
#set figure(gap: 0.6em)

#set page(
  paper: "a4",
  // A document without a number is a draft: a watermark behind every page (its word is in the header too).
  background: if doc.draft { rotate(-45deg, text(size: 110pt, fill: luma(232), weight: "bold", "DRAFT")) },
  margin: (x: 2cm, top: 2.4cm, bottom: 2.4cm),
  header: context {
    set text(size: 8pt, fill: luma(80))
    if doc.draft { align(center, text(weight: "bold", fill: rgb("#b03030"), "DRAFT - not for signature")) }
    if counter(page).get().first() > 1 {
      grid(columns: (1fr, auto), doc.title, [#doc.doc_number Rev. #doc.revision])
      line(length: 100%, stroke: 0.4pt + luma(150))
    }
  },
  footer: context {
    set text(size: 8pt, fill: luma(80))
    line(length: 100%, stroke: 0.4pt + luma(150))
    grid(columns: (1fr, auto, 1fr),
      align(left)[#doc.doc_number Rev. #doc.revision],
      align(center)[#doc.classification],
      align(right)[Page #counter(page).display() of #counter(page).final().first()])
  },
)

// Associated files (PDF/A-3): the result manifests and the requirements file.
#for a in doc.attachments {
  pdf.attach(a.name, relationship: a.relationship, mime-type: a.mime, description: a.description)
}

#let previous = none
#for s in doc.sections {
  // Appendices are numbered A, B, ... from their own start.
  if s.part == "appendix" and previous != "appendix" { counter(heading).update(0) }
  previous = s.part
  import "parts/" + s.kind + ".typ": render
  render(s, doc)
}
