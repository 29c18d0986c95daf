"""The package version, in one place (pyproject reads it; ``biomech --version`` prints it)."""
__version__ = "0.1.0"
