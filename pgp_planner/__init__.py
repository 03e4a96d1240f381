"""Belief-space planning core for pgp-fetch: POMCPOW, domains, episodes and search-tree data.

Pure Python and numpy: no ROS import here, so a ROS node (written elsewhere) can wrap it.
"""
