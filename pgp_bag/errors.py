"""Why a bag cannot be used, as exception types the CLIs turn into one-line messages."""

from __future__ import annotations


class BagError(Exception):
    """A bag cannot be read or written; the message says which bag and why."""


class BagMetadataError(BagError):
    """metadata.yaml is missing, unparsable, or disagrees with the storage file."""


class BagStorageError(BagError):
    """The .mcap storage file is missing, cut short or corrupt."""


class BagTypeError(BagError):
    """A message type is unknown to the typestore (neither Jazzy's nor ours)."""


class BagExistsError(BagError):
    """The output folder of a recording exists already; bags are never overwritten."""
