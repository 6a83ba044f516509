"""The bag library's exceptions."""
from __future__ import annotations


class BagError(RuntimeError):
    """A bag could not be opened, read or written; the message names the file and what failed."""


class ImageDecodeError(ValueError):
    """One image message could not be turned into an array."""
