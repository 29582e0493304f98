"""Scripted experts, one module per task family; see :class:`experts.base.Expert`."""

from experts.base import Expert

__all__ = ["Expert"]
