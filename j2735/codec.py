"""The raw level of the codec: UPER bytes <-> the J2735 value tree, strictly.

The value tree is what asn1tools produces for a ``MessageFrame``, with every open type
decoded in place: ``{"messageId": 20, "value": {"coreData": {...}, "partII": [{"partII-Id":
0, "partII-Value": {...}}], "regional": [{"regionId": 128, "regExtValue": b"..."}]}}``.
Integers are in J2735 units, OCTET STRINGs are ``bytes``, BIT STRINGs ``(bytes, bits)``
and ENUMERATEDs their names. Regional content is carried as the bytes of its open type
(the standard defines no regional BSM content), so it re-encodes byte-exactly.

Decoding goes in steps through the open types: the frame, then the message by
``messageId``, then each Part II element by ``partII-Id``. Each step must consume its
bytes exactly: trailing bytes, non-zero padding, truncation, constraint violations and
non-BSM messages raise :class:`~j2735.errors.J2735DecodeError` with the field path and
the bit offset from the start of the frame.
"""

from __future__ import annotations

from typing import Any

from asn1tools.codecs import ErrorWithLocation, uper

from .errors import J2735DecodeError, J2735EncodeError, shown
from .message_ids import BSM_MESSAGE_ID, PART_II_TYPES, message_type_name
from .spec import Decoder, type_node

__all__ = ["decode_raw", "encode_raw"]

RawFrame = dict[str, Any]

_FRAME = type_node("MessageFrame")
_BSM = type_node("BasicSafetyMessage")
_PART_II = {pid: type_node(name) for pid, name in PART_II_TYPES.items()}


def _location(exc: ErrorWithLocation, node) -> str:
    """The dotted field path of an asn1tools error, below `node`."""
    exc.add_location(node)
    names = [loc.name for loc in exc.location[::-1] if loc.name]
    return ".".join(names[1:])


def _join(prefix: str, path: str) -> str:
    return f"{prefix}.{path}" if prefix and path else prefix or path


def _lead(field: str) -> str:
    return f"{field}: " if field else ""


def _decode_exact(node, data: bytes, prefix: str, base_bit: int):
    """Decode `data` as `node`, requiring that it consumes exactly all of `data`.

    Returns the value and the absolute bit offsets where its open types' contents start.
    """
    decoder = Decoder(data)
    try:
        value = node.decode(decoder)
    except ErrorWithLocation as exc:
        field = _join(prefix, _location(exc, node))
        offset = getattr(exc, "offset", None)
        offset = base_bit + (decoder.number_of_read_bits() if offset is None else offset)
        message = str(exc.message)
        if message == "out of data":
            message = f"truncated: {node.name} needs more than the {len(data)} bytes given"
        raise J2735DecodeError(f"{field or node.name}: {message} (at bit offset {offset})",
                               field=field, bit_offset=offset) from None
    except Exception as exc:  # asn1tools internals on garbage input
        offset = base_bit + decoder.number_of_read_bits()
        raise J2735DecodeError(f"{_lead(prefix)}malformed {node.name} "
                               f"({type(exc).__name__}: {exc}) (at bit offset {offset})",
                               field=prefix, bit_offset=offset) from None
    used = decoder.number_of_read_bits()
    spare = 8 * len(data) - used
    if spare >= 8:
        offset = base_bit + used
        raise J2735DecodeError(
            f"{_lead(prefix)}{spare // 8} trailing byte(s) after {node.name} "
            f"(it ends in byte {(used + 7) // 8} of {len(data)}) (at bit offset {offset})",
            field=prefix, bit_offset=offset)
    if "1" in decoder.value[used:]:
        offset = base_bit + used
        raise J2735DecodeError(
            f"{_lead(prefix)}non-zero padding bits after {node.name} "
            f"(at bit offset {offset})", field=prefix, bit_offset=offset)
    return value, [base_bit + start for start in decoder.open_type_starts]


def _refuse_other_message(message_id: int) -> None:
    if message_id != BSM_MESSAGE_ID:
        raise J2735DecodeError(
            f"messageId {message_id} ({message_type_name(message_id)}) is not a BSM",
            field="messageId", bit_offset=1)


def decode_raw(data: bytes | bytearray | memoryview) -> RawFrame:
    """Decode a UPER ``MessageFrame`` holding a BSM into its raw value tree.

    Raises:
        J2735DecodeError: the bytes are not exactly one valid BSM MessageFrame.
    """
    return decode_frame(data, part_ii=True)


def decode_frame(data: bytes | bytearray | memoryview, *, part_ii: bool) -> RawFrame:
    """:func:`decode_raw`, or with ``part_ii=False`` everything it checks except the
    content of each ``partII-Value`` open type, which stays its bytes (its id, length and
    place are checked). For :mod:`j2735.bulk`, which decodes Part I only by default."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise J2735DecodeError(f"expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if not data:
        raise J2735DecodeError("empty input: a MessageFrame is at least 3 bytes",
                               bit_offset=0)
    if len(data) >= 2 and not data[0] & 0x80:
        # Refuse another message by its id before its (unknown to us) body is looked at.
        _refuse_other_message((data[0] << 8 | data[1]) & 0x7FFF)
    frame, (value_start,) = _decode_exact(_FRAME, data, "", 0)
    _refuse_other_message(frame["messageId"])
    bsm, starts = _decode_exact(_BSM, frame["value"], "value", value_start)
    for index, part in enumerate(bsm.get("partII", ())):
        part_id = part["partII-Id"]
        field = f"value.partII[{index}].partII-Value"
        node = _PART_II.get(part_id)
        if node is None:
            raise J2735DecodeError(
                f"value.partII[{index}].partII-Id: {part_id} is not a Part II id J2735 "
                f"defines ({', '.join(f'{k} {v}' for k, v in PART_II_TYPES.items())})",
                field=f"value.partII[{index}].partII-Id", bit_offset=starts[index])
        if not part_ii:
            continue
        part["partII-Value"], _ = _decode_exact(node, part["partII-Value"],
                                                f"{field}({node.name})", starts[index])
    frame["value"] = bsm
    return frame


def _encode_node(node, value, prefix: str) -> bytes:
    encoder = uper.Encoder()
    try:
        node.encode(value, encoder)
    except ErrorWithLocation as exc:
        field = _join(prefix, _location(exc, node))
        raise J2735EncodeError(f"{field or node.name}: {exc.message}", field=field,
                               value=value) from None
    except (TypeError, KeyError, ValueError, AttributeError, IndexError) as exc:
        raise J2735EncodeError(f"{prefix or node.name}: cannot encode {node.name} from "
                               f"{shown(value)} ({type(exc).__name__}: {exc})",
                               field=prefix, value=value) from None
    return bytes(encoder.as_bytearray())


def encode_raw(frame: RawFrame) -> bytes:
    """Encode a raw value tree (as :func:`decode_raw` returns) into UPER bytes.

    Raises:
        J2735EncodeError: the tree is not a valid BSM MessageFrame; the message names the
            field, the value and what was allowed.
    """
    if not isinstance(frame, dict):
        raise J2735EncodeError(f"expected a MessageFrame mapping, got {type(frame).__name__}",
                               value=frame)
    message_id = frame.get("messageId")
    if message_id != BSM_MESSAGE_ID:
        raise J2735EncodeError(f"messageId: {message_id!r} is not {BSM_MESSAGE_ID} "
                               f"(BasicSafetyMessage), the only message v2vsim encodes",
                               field="messageId", value=message_id)
    bsm = frame.get("value")
    if not isinstance(bsm, dict):
        raise J2735EncodeError(f"value: expected a BasicSafetyMessage mapping, got {shown(bsm)}",
                               field="value", value=bsm)
    parts = bsm.get("partII")
    if parts is not None:
        if not isinstance(parts, (list, tuple)):
            raise J2735EncodeError(f"value.partII: expected a list, got {shown(parts)}",
                                   field="value.partII", value=parts)
        encoded_parts = []
        for index, part in enumerate(parts):
            prefix = f"value.partII[{index}]"
            if not isinstance(part, dict) or set(part) != {"partII-Id", "partII-Value"}:
                raise J2735EncodeError(f"{prefix}: expected {{'partII-Id', 'partII-Value'}}, "
                                       f"got {shown(part)}", field=prefix, value=part)
            node = _PART_II.get(part["partII-Id"])
            if node is None:
                raise J2735EncodeError(
                    f"{prefix}.partII-Id: {part['partII-Id']!r} is not one of "
                    f"{sorted(PART_II_TYPES)}", field=f"{prefix}.partII-Id",
                    value=part["partII-Id"])
            content = _encode_node(node, part["partII-Value"],
                                   f"{prefix}.partII-Value({node.name})")
            encoded_parts.append({"partII-Id": part["partII-Id"], "partII-Value": content})
        bsm = {**bsm, "partII": encoded_parts}
    value = _encode_node(_BSM, bsm, "value")
    return _encode_node(_FRAME, {**frame, "value": value}, "")
