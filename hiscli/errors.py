"""Error types.  An `InputError` is the user's fault: the CLI prints its line(s) and exits 2."""


class InputError(Exception):
    """Bad input: a config, recording or option.  The message names the file, key or object.

    `details` are further problems of the same input, one line each, printed below the first line
    (hiscli.config.load.problems_error builds such an error from a list of problems)."""

    def __init__(self, where: str, what: str, details: list[str] | tuple[str, ...] = ()):
        self.where = where
        self.what = what
        self.details = list(details)
        super().__init__(f"{where}: {what}")
