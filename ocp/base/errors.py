"""The errors a user sees: each is printed as one line, with the exit status it carries."""

from __future__ import annotations


class UserError(Exception):
    """A problem the user can fix, printed as one line; exit status ``code`` (2: bad input,
    1: a solve that failed)."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code
