"""One exception for every kind of bad input, so the command line can print one line and exit 2."""


class InputError(Exception):
    """A malformed or impossible input: which file, which field, and why."""

    def __init__(self, path: str, field: str, reason: str):
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: {field}: {reason}" if field else f"{self.path}: {reason}")
