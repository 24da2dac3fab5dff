"""Metrics, and the scores of a trained network that fit and the benchmarks share. May import:
hprnnpb.nn, hprnnpb.data, hprnnpb.inference, hpcommon."""
