"""The user's mistakes: one exception the command line prints as one line, with exit code 2."""
from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """A mistake in what the user asked for; printed as one line, exit code 2."""
