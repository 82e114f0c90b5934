#import "../common.typ": plain-section
#let render(s, doc) = plain-section(s)
