"""Pieces every package of the toolkit shares: argument checks and the error convention,
settings dataclasses and the command-line options built from them, atomic files, progress
reports and the input encoding. Imports the standard library, numpy and tqdm only."""
