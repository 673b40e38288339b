"""Exceptions a user can cause; the CLI turns them into one message and exit code 2."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class UserError(Exception):
    """A problem with the user's input (file, option, setting) that the user can fix.

    The message names the problem and the fix; the CLI prints it without a traceback.
    """


class TrimError(UserError):
    """Trim did not converge; carries the final residual."""

    def __init__(self, message: str, residual: float) -> None:
        super().__init__(message)
        self.residual = residual


@contextlib.contextmanager
def prefixed(
    prefix: str, catch: type[Exception] = UserError, raise_as: type[Exception] = UserError
) -> Iterator[None]:
    """Re-raise a ``catch`` raised inside as ``raise_as(prefix + its message)``: the field that named it."""
    try:
        yield
    except catch as exc:
        raise raise_as(f"{prefix}{exc}") from None
