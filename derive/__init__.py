"""Symbolic derivation of the exact normal form (SymPy) and its code generation (CasADi)."""
