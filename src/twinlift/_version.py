"""The package version: one home, read by the package, the CLI and the archive writers."""

__version__ = "0.1.0"
