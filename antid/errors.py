"""Errors a user can cause. Each carries a one-line message for ``error: ...``."""
from __future__ import annotations


class AntidError(ValueError):
    """Bad input, bad parameters or data that cannot support the requested model."""


class IdentificationError(AntidError):
    """The data cannot give the requested model (too short, no excitation, ...)."""
