"""One module per file format: `read(path, where) -> RawFile` and `write(run, path, units)`."""
