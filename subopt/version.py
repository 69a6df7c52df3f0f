"""subopt's version: a leaf that every layer may read (summary.json's provenance, the command
line's ``--version``), and that ``pyproject.toml`` takes the package's version from."""
__version__ = "0.1.0"
