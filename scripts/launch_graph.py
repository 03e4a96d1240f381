#!/usr/bin/env python3
"""Start the node graph of a YAML file: ``launch_graph.py config/graph.yaml [--record]``."""

import sys

from pgp_launch.cli import main

if __name__ == "__main__":
    sys.exit(main())
