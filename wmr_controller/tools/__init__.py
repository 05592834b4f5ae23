"""Command-line tools (thin argparse shells around pure cores)."""
