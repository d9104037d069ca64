"""One module per command; the only place that opens and writes files."""
