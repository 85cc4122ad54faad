"""Predictions: continuum elasticity of the pile and micromechanical moduli."""
