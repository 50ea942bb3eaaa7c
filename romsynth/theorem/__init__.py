"""Theorem 2 of the paper: its exact arithmetic and the searches that choose its constants."""
