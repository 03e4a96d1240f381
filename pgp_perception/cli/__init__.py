"""Command-line entry points of perception: each only parses arguments and calls the core."""
