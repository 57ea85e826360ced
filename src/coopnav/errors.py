"""Errors a user can cause, reported by the command line as one line with exit status 2."""

from __future__ import annotations


class CoopnavError(Exception):
    """A problem with the user's input: a file, a value or a path.

    The message is one line that says what is wrong, where, and what to do.
    """


class MapFileError(CoopnavError):
    """A map file that cannot be read: missing, empty, truncated or of an unknown format."""

    def __init__(self, path: object, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


class ConfigError(CoopnavError, ValueError):
    """A config that does not validate: an unknown key or a bad value.

    A ``ValueError`` too, as pydantic's ``ValidationError`` it replaces. ``where`` is the
    source (a file and line, ``--set KEY``, or the model built), ``key`` the dotted key and
    ``problem`` what is wrong with it.
    """

    def __init__(self, where: str, key: str, problem: str) -> None:
        super().__init__(f"{where}: {key}: {problem}")
        self.where = where
        self.key = key
        self.problem = problem

    def at(self, where: str) -> ConfigError:
        """The same error, located at ``where``."""
        return ConfigError(where, self.key, self.problem)
