"""Physical models of subopt, one module per physical part.

These modules know nothing of YAML, files, plots or solvers: they take numbers or CasADi
symbols and return CasADi expressions (SX- and MX-compatible).
"""
