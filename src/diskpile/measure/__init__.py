"""Measurements on Frames: tessellation of the disk centres and per-disk strain."""
