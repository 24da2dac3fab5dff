"""Sequence datasets and files read as plain data. May import: hpcommon (and torch, numpy)."""
