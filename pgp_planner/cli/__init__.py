"""Thin command-line entry points: parse arguments, call the core, print."""
