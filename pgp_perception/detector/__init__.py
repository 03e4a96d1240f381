"""Mask R-CNN with Monte-Carlo dropout in the box head, trained from scratch."""
