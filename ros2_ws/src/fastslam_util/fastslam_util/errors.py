"""Base classes of the errors the packages raise (standard library only).

* :class:`InvalidInputError`: input a core rejects (a ``ValueError``), with a short
  machine-readable ``reason`` that a node counts in its status and logs; the core's state
  is unchanged.
* :class:`ConfigError`: a configuration field with an invalid value, named in ``field``.
* :class:`FileError`: a file or folder that cannot be read or written; the message names
  it (and the line, where there is one).
"""
from pathlib import Path


class InvalidInputError(ValueError):
    """Input rejected by a core; its state is unchanged.

    Parameters
    ----------
    reason : str
        Machine-readable kind of rejection, e.g. ``'covariance_not_symmetric'``.
    message : str
        Human-readable detail.
    """

    def __init__(self, reason: str, message: str):
        super().__init__(f'{reason}: {message}')
        self.reason = reason


class ConfigError(ValueError):
    """A configuration field with an invalid value.

    Parameters
    ----------
    field : str
        Name of the offending field.
    message : str
        Human-readable detail.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field


class FileError(Exception):
    """A file or folder that cannot be read or written.

    Parameters
    ----------
    path : path-like
        The file or folder concerned.
    reason : str
        What is wrong, without the path.
    line : int, optional
        1-based line number in the file.
    """

    def __init__(self, path, reason: str, line=None):
        self.path = Path(path)
        self.reason = reason
        self.line = line
        where = self.path if line is None else f'{self.path}:{line}'
        super().__init__(f'{where}: {reason}')
