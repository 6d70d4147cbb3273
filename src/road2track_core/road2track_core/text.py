"""Text for messages: the suite's one way to show a value, shortened, in an error message.

Plain Python with no imports beyond the standard library, so every plain package may use it
(``motion_sickness`` and ``road2track_core`` both do).
"""

from __future__ import annotations

#: Values shown by ``repr`` (a bounded text); any other object is shown by its type's name.
_SCALARS = (bytes, bytearray, bool, int, float, complex, type(None))


def shorten(value: object, limit: int = 120, quote: bool = False) -> str:
    """Return ``value`` as text for a message, cut to ``limit`` characters (and a count).

    * a string as it is (``quote``: its ``repr``); past ``limit`` characters its first
      ``limit`` and ``... (N characters)``;
    * bytes, a number, a bool or None: its ``repr``, cut the same way;
    * a dict, list, tuple or set: ``a list of 3 item(s)`` (never a huge text);
    * any other object: its type's name.

    :param limit: characters kept of a long text (> 0).
    :param quote: show a string as its ``repr`` (``'abc'``), as a value is named in a message.
    """
    if isinstance(value, (dict, list, tuple, set, frozenset)):
        return f'a {type(value).__name__} of {len(value)} item(s)'
    if isinstance(value, str):
        if len(value) <= limit:
            return repr(value) if quote else value
        head = value[:limit]
        return f'{head!r}... ({len(value)} characters)' if quote else \
            f'{head}... ({len(value)} characters)'
    text = repr(value) if isinstance(value, _SCALARS) else type(value).__name__
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


def file_value(value: object) -> str:
    """Return a value read from a user's file as a message names it: quoted, at most 60 characters.

    The DBC layer and the CAN mapping file's checks name values this way
    (:func:`shorten` with ``limit=60, quote=True``).
    """
    return shorten(value, limit=60, quote=True)
