"""Measurements on Frames: tessellation of the disk centres and per-disk strain.

Room: measurements on Frames. Imports nothing of diskpile.
"""
