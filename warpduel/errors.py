"""User-facing errors: one line of cause, one optional hint, never a traceback in the CLI."""

from __future__ import annotations


class WarpduelError(Exception):
    """A problem the user can fix (bad file, bad flag value). The CLI prints it as one line."""

    def __init__(self, message: str, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message} (hint: {self.hint})"


class AssetError(WarpduelError):
    """A character or arena USD that does not follow warpduel's conventions."""

    def __init__(self, path: str, problem: str, hint: str | None = None):
        super().__init__(f"{path}: {problem}", hint)
        self.path = path
        self.problem = problem


class MotionError(WarpduelError):
    """A motion-capture file that cannot be read or mapped onto the character."""

    def __init__(self, path: str, problem: str, line: int | None = None, hint: str | None = None):
        where = f"{path}:{line}" if line is not None else path
        super().__init__(f"{where}: {problem}", hint)
        self.path = path
        self.line = line
