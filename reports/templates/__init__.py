"""Typst templates of the report (a package only so that installs ship the .typ files)."""
