"""What marjam refuses, as one family of exceptions: the command line turns each into exit 2.

Every refusal names where the bad input is (the file, the key or entry where known) and what
is wrong with it, in one paragraph; anything else that fails is a bug or the machine's
(exit 1).
"""


class InvalidInput(ValueError):
    """Input marjam refuses: a bad value, flag, file or combination of them."""


class InvalidConfig(InvalidInput):
    """A configuration (scenario, training, algorithm or experiment) with a bad value:
    ``<source>: <key.path>: <value>: <reason>``."""


class BadFile(InvalidInput):
    """A file marjam wrote (or should have) that cannot be read back: missing, empty, truncated,
    corrupt (its checksum fails), of another format, or with contents that disagree."""


class Notice(UserWarning):
    """A warning of marjam's own (not a bug's): the command line shows it as one line,
    ``marjam: warning: ...``, without a source location."""
