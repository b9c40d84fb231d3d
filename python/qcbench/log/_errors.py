"""The reader's errors and warnings. Every message names the file, as the bench's do."""


class LogError(Exception):
    """A log that cannot be read. ``kind`` is one of ``"io"``, ``"not-mcap"``, ``"truncated"``
    (a cut file with nothing usable in it), ``"damaged"`` (CRC mismatch, undecodable chunk, bad
    record), ``"content"`` (a readable MCAP file that breaks the qcbench log contract) or
    ``"internal"`` (a bug in the reader)."""

    _PREFIX = {
        "io": "",
        "not-mcap": "not an MCAP file: ",
        "truncated": "truncated: ",
        "damaged": "damaged MCAP file: ",
        "content": "not a valid qcbench log: ",
        "internal": "internal error: ",
    }

    def __init__(self, path, kind, detail):
        self.path = str(path)
        self.kind = kind
        self.detail = detail
        super().__init__(f"{self.path}: {self._PREFIX.get(kind, '')}{detail}")


class LogWarning(UserWarning):
    """Something odd that did not prevent reading (a truncated file, a failed run, ...)."""
