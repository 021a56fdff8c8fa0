"""One exception for every kind of bad input, so the command line can print one line and exit 2."""


import os
import sys
from typing import Callable

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class InputError(Exception):
    """A malformed or impossible input: which file, which field, and why."""

    def __init__(self, path: str, field: str, reason: str):
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: {field}: {reason}" if field else f"{self.path}: {reason}")


def guarded(command: Callable[[], int], interrupted: str = "interrupted") -> int:
    """Run a command-line entry point: bad input is one line on stderr and exit 2, never a
    traceback; Ctrl-C is one line and exit 130."""
    try:
        return command()
    except InputError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stdout = open(os.devnull, "w")
        return 0
