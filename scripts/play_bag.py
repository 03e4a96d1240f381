#!/usr/bin/env python3
"""Replay a bag: ``play_bag.py BAG [--rate R] [--step] [--no-clock] [--domain-id N]``."""

import sys

from pgp_bag.player import main

if __name__ == "__main__":
    sys.exit(main())
