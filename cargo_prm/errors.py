"""Exceptions that the command line turns into one-line messages and exit codes.

Every error a user can cause derives from :class:`CargoPrmError`; its message is one line that
says what is wrong and how to fix it. ``exit_code`` is what ``cargo-prm`` exits with.
"""

from __future__ import annotations


class CargoPrmError(Exception):
    """Base class of the errors a user can cause (bad input, no path)."""

    exit_code: int = 2


class InputError(CargoPrmError, ValueError):
    """Bad input: a missing or malformed file, a bad number, a start inside an obstacle."""

    exit_code = 2


class RoadmapFileError(InputError):
    """A roadmap file that is corrupt, of an unknown version, or built for another map."""


class NoPathError(CargoPrmError):
    """The query is well formed but the roadmap holds no path between start and goal."""

    exit_code = 1


class LinkError(CargoPrmError):
    """The vehicle did not answer as the protocol requires (time-out, refusal, silence)."""

    exit_code = 1
