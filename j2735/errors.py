"""The j2735 error hierarchy: every failure of the codec is a :class:`J2735Error`.

Messages name the field (as a dotted ASN.1 path such as ``coreData.speed``), the value and
what was allowed; decode errors also carry the bit offset from the start of the frame where
it is known.
"""

from __future__ import annotations

__all__ = ["J2735Error", "J2735EncodeError", "J2735DecodeError", "shown"]

_LIMIT = 60
"""Characters of a value's repr a message shows at most."""


class J2735Error(ValueError):
    """Root of all j2735 errors.

    Attributes:
        field: dotted path of the field concerned (``""`` for the whole frame).
    """

    def __init__(self, message: str, *, field: str = "") -> None:
        super().__init__(message)
        self.field = field


class J2735EncodeError(J2735Error):
    """A value cannot be expressed by the field it is meant for.

    Attributes:
        value: the offending value (``None`` when a required field is missing).
    """

    def __init__(self, message: str, *, field: str = "", value: object = None) -> None:
        super().__init__(message, field=field)
        self.value = value


class J2735DecodeError(J2735Error):
    """Bytes are not a valid BSM MessageFrame.

    Attributes:
        bit_offset: offset from the start of the frame [bits] where decoding failed, or
            ``None`` when it is not known.
    """

    def __init__(self, message: str, *, field: str = "", bit_offset: int | None = None) -> None:
        super().__init__(message, field=field)
        self.bit_offset = bit_offset


def shown(value: object) -> str:
    """``value`` as an error message shows it, in one short line whatever the input: its
    repr when that is short; else a container as its type and size (``a tuple of 24
    items (PathPoint)``, ``a dict of 30 keys (coreData, partII, ...)``), and anything
    else as the start of its repr, with the length of a string or bytes."""
    text = repr(value)
    if len(text) <= _LIMIT:
        return text
    kind = type(value).__name__
    if isinstance(value, dict):
        keys = ", ".join(map(str, value))
        keys = keys if len(keys) <= _LIMIT else keys[:_LIMIT].rsplit(", ", 1)[0] + ", ..."
        return f"a {kind} of {len(value)} keys ({keys})"
    if isinstance(value, (list, tuple, set, frozenset)):
        kinds = {type(item).__name__ for item in value}
        return f"a {kind} of {len(value)} items" + (f" ({kinds.pop()})" if len(kinds) == 1
                                                    else "")
    if isinstance(value, (str, bytes, bytearray)):
        unit = "characters" if isinstance(value, str) else "bytes"
        return f"{text[:_LIMIT]}... ({len(value)} {unit})"
    return f"{text[:_LIMIT]}..."
