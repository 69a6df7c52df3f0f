"""Error types and process exit codes, shared by the API and the CLI."""
from __future__ import annotations

#: Exit codes of the ``subopt`` command (documented in the README).
EXIT_OK = 0
EXIT_FAILED = 1          # a simulation that failed (integrator error), or an internal error
EXIT_INPUT = 2           # bad scenario file or command line
EXIT_INTERRUPTED = 130   # SIGINT / SIGTERM
EXIT_NOT_RECOVERED = 10  # a recovery (recovery:) that ran well and did not recover the boat
# solver statuses have their own (ocp/status.py): 3-8


# every character str.splitlines() breaks on, shown escaped: an error stays one line even when
# a (hand-edited or mutated) key contains a line break
_BREAKS = {c: repr(chr(c))[1:-1] for c in (0x0A, 0x0B, 0x0C, 0x0D, 0x1C, 0x1D, 0x1E, 0x85,
                                           0x2028, 0x2029)}


def one_line(text: str) -> str:
    return text.translate(_BREAKS)


class SuboptError(Exception):
    """Base class of the errors subopt reports as one line, without a traceback."""

    exit_code = EXIT_FAILED


class ScenarioError(SuboptError):
    """A scenario or vessel file that cannot be used, located by file, line and key path."""

    exit_code = EXIT_INPUT

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 key: str | None = None):
        self.message, self.file, self.line, self.key = message, file, line, key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file + (f":{self.line}" if self.line else "") + ": "
        key = f"{self.key}: " if self.key else ""
        return one_line(f"{where}{key}{self.message}")


class OutputError(SuboptError):
    """A results folder that cannot be written without destroying something that is not
    subopt's (a file, or a folder of other files): bad command-line input."""

    exit_code = EXIT_INPUT

    def __init__(self, message: str):
        super().__init__(one_line(message))


class ScenarioWarning(UserWarning):
    """What a scenario allows but a user should know before the run: one line, located like a
    ScenarioError (``file:line: key: ...``). The command line prints it as ``warning: ...``."""
