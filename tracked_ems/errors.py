"""The one user-facing error type.

``InputError`` means: something the user gave us (a file, a message, a parameter, a value) is
wrong, and the message says what and where. It is a ``ValueError`` so callers written against
``ValueError`` keep working. The CLI and the nodes catch only this type: any other exception,
a numpy ``ValueError`` from a bug included, is reported as a bug with its traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input, named in the message (file:section.key, topic, field, value)."""
