"""Paths: the Path contract, the built-in curves, splines, expression and surface curves, projection."""
