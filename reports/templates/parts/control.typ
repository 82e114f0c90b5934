#import "../common.typ": plain-section
#let render(s, doc) = {
  plain-section(s)
  v(1em)
  text(size: 8.5pt)[Signatures certify that the document was prepared, independently checked and approved
  for the purpose stated in its scope. Dates are ISO 8601; an empty date means not yet signed.]
}
