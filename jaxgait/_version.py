"""The package version (one place: the package and the sweep stores it writes read it here)."""

__version__ = "0.1.0"
