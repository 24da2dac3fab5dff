"""Runnable benchmarks: each writes NAME.md, NAME.json and NAME_*.png into an output folder."""
