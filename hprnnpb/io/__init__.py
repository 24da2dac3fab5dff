"""Checkpoints: a trained network, its PB table, its training settings and metadata in one
file. May import: hprnnpb.nn, .data, .training, hpcommon."""
