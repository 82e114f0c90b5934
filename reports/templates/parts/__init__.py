"""One Typst template part per section kind (reports/sections/<kind>.py lays out with parts/<kind>.typ)."""
