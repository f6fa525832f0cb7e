"""What went wrong, and the exit status it earns: the error classes of :mod:`coahrs.pipeline`.

Two kinds of failure, told apart because a user fixes them differently:

- a **usage error** (:class:`UsageError`, exit status 2): bad options, parameter names or
  values; nothing was read or written;
- an **input error** (:class:`InputError`, a :class:`coahrs.io.RecordingError`, an
  :class:`OSError` or any other :class:`ValueError` of the library, exit status 1): a file that
  cannot be read, or data the library rejects.

:func:`classify` maps any exception to ``(exit status, one-line message)``; the ``coahrs``
command and ``coahrs batch`` both report errors through it.

Messages name the Python keywords (``rate_hz=``); an error about one option carries it as
``option``, a ``(keyword, example)`` pair, and ``message(spell)`` rephrases the message with
``spell(keyword, example)`` (the command line passes one that says ``--rate HZ``).
"""

from __future__ import annotations

__all__ = ["EXIT_OK", "EXIT_INPUT", "EXIT_USAGE", "UsageError", "InputError", "classify", "message_of",
           "one_line"]

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


class _Error(ValueError):
    """An error whose message may name an option: ``text`` holds ``{option}`` where it does."""

    def __init__(self, text, *, option=None):
        self.text = str(text)
        #: ``(keyword, example)`` of the option the message names, or None.
        self.option = None if option is None else (str(option[0]), option[1])
        super().__init__(self.message(_python_spelling))

    def message(self, spell) -> str:
        """The message with its option spelled by ``spell(keyword, example)``."""
        if self.option is None:
            return self.text
        return self.text.replace("{option}", spell(*self.option))

    def __reduce__(self):
        return (_rebuild, (type(self), self.text, self.option))


def _rebuild(cls, text, option):
    return cls(text, option=option)


def _python_spelling(keyword, example=None) -> str:
    return f"{keyword}=" if example is None else f"{keyword}={example!r}"


class UsageError(_Error):
    """Bad options, parameter names or values (exit status 2).

    Parameters
    ----------
    text : str
        The message; ``{option}`` in it is where the option is named.
    option : tuple, optional
        ``(keyword, example)``: the option's Python keyword (a field of the option dataclasses
        of :mod:`coahrs.pipeline`) and the value given, or None for a message naming the keyword
        alone. The message says ``keyword=example``; :meth:`message` rephrases it.
    """


class InputError(_Error):
    """A file that cannot be read, or data the library rejects (exit status 1); the parameters
    are those of :class:`UsageError`."""


def one_line(msg) -> str:
    """``msg`` as one line (runs of white space, newlines included, become one space)."""
    return " ".join(str(msg).split())


def message_of(exc, spell=None) -> str:
    """The message of ``exc``: rephrased by ``spell`` where it is about an option and says how
    (an ``option`` attribute and a ``message(spell)`` method), else ``str(exc)``."""
    rephrase = getattr(exc, "message", None)
    if spell is not None and getattr(exc, "option", None) is not None and callable(rephrase):
        return str(rephrase(spell))
    return str(exc)


def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror.lower() if exc.strerror.istitle() else exc.strerror}"
    return str(exc)


def classify(exc: BaseException, spell=None) -> tuple:
    """``(exit status, one-line message)`` of an exception.

    Parameters
    ----------
    exc : BaseException
        The error.
    spell : callable, optional
        ``spell(keyword, example) -> str``: how to name an option in the message (see the module
        docstring); default: the Python keyword, as the message already says.

    Returns
    -------
    tuple
        ``(EXIT_USAGE, message)`` for a :class:`UsageError`; ``(EXIT_INPUT, message)`` for an
        :class:`InputError`, a :class:`coahrs.io.RecordingError`, an :class:`OSError` or another
        :class:`ValueError`; ``(EXIT_INPUT, "internal error: TYPE: message")`` for anything else
        (a bug).
    """
    if isinstance(exc, UsageError):
        return EXIT_USAGE, one_line(message_of(exc, spell))
    if isinstance(exc, OSError):
        return EXIT_INPUT, one_line(_os_message(exc))
    if isinstance(exc, ValueError):            # InputError, RecordingError, the library rejecting the data
        return EXIT_INPUT, one_line(message_of(exc, spell))
    return EXIT_INPUT, one_line(f"internal error: {type(exc).__name__}: {exc}")
