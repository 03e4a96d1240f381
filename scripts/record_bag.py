#!/usr/bin/env python3
"""Record a graph's topics: ``record_bag.py --output bags/x [--topics ...] [--duration S]
[--domain-id N]`` (Ctrl-C closes the bag)."""

import sys

from pgp_bag.recorder import main

if __name__ == "__main__":
    sys.exit(main())
