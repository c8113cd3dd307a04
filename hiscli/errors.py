"""Error types.  An `InputError` is the user's fault: the CLI prints its one line and exits 2."""


class InputError(Exception):
    """Bad input: a config, recording or option.  The message names the file, key or object."""

    def __init__(self, where: str, what: str):
        self.where = where
        self.what = what
        super().__init__(f"{where}: {what}")
