// Contents, list of figures and list of tables, built by Typst from the document itself.
#let render(s, doc) = {
  pagebreak(weak: true)
  let count(type) = doc.sections.map(x => x.blocks.filter(b => b.type == type).len()).sum(default: 0)
  outline(title: [Contents], depth: 2, indent: auto)
  if count("figure") > 0 {
    v(1.2em)
    outline(title: [List of figures], target: figure.where(kind: image))
  }
  if count("table") > 0 {
    v(1.2em)
    outline(title: [List of tables], target: figure.where(kind: table))
  }
}
