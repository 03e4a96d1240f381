"""POMDP domains the search plans in."""
