"""The package version: one home, read by the package, the CLI and the archive writers.

``CITATION.cff`` repeats it (``version:``); tests/test_first_contact.py checks that they agree.
"""

__version__ = "0.1.0"
