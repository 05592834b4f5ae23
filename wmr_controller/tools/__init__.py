"""Command-line tools (thin: argument checks, files, plots; the work is in the cores)."""
