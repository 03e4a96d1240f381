"""Search-tree data: every simulation of every tree as one labelled trajectory."""

from pgp_planner.tree_data.export import tree_arrays, write_tree
from pgp_planner.tree_data.manifest import Manifest, TreeFile, code_version
from pgp_planner.tree_data.reader import PrefixSample, Trajectory, TreeData, TreeDataset

__all__ = [
    "Manifest",
    "PrefixSample",
    "Trajectory",
    "TreeData",
    "TreeDataset",
    "TreeFile",
    "code_version",
    "tree_arrays",
    "write_tree",
]
