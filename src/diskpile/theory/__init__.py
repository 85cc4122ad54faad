"""Predictions: continuum elasticity of the pile and micromechanical moduli.

Room: theories to hold measurements against. Imports nothing of diskpile.
"""
