"""The version of vlink: defined here once (pyproject.toml reads it; the CLI prints it)."""

__version__ = "0.2.0"
