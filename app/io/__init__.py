"""Reading and writing recordings: the gyrocal CSV contract and the published formats."""

from .recording import Recording

__all__ = ["Recording"]
