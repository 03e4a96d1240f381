"""Learning from search trees: datasets, networks, losses, training and guided search
(PGP, SF-PGP and IGP on the light-dark room; docs/learning.md)."""
