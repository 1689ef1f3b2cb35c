"""softprio's version (a module of its own: read by modules the package root imports)."""

__version__ = "0.1.0"
