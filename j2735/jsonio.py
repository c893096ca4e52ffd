"""JSON and XER forms of the raw value tree.

JSON follows the conventions of the recorded decodes in the conformance set: OCTET STRING
as lower-case hex, BIT STRING as ``[hex, number_of_bits]``, ENUMERATED by name, open types
decoded in place. Reading JSON back is driven by the schema, so every mismatch is reported
with its field path and what was expected.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from typing import Any

from asn1tools.codecs import per

from .errors import J2735EncodeError, shown
from .message_ids import PART_II_TYPES
from .spec import type_node, xer_specification

__all__ = ["raw_to_jsonable", "raw_from_jsonable", "raw_to_xer"]

_HEX = re.compile(r"(?:[0-9a-fA-F]{2})*")


def raw_to_jsonable(value: Any) -> Any:
    """The raw tree with bytes as hex and BIT STRINGs as ``[hex, bits]`` (JSON-ready)."""
    if isinstance(value, dict):
        return {key: raw_to_jsonable(item) for key, item in value.items()}
    if isinstance(value, list):
        return [raw_to_jsonable(item) for item in value]
    if isinstance(value, tuple):
        return [value[0].hex(), value[1]]
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex()
    return value


def _fail(path: str, message: str, value: Any) -> J2735EncodeError:
    return J2735EncodeError(f"{path or 'frame'}: {message}", field=path, value=value)


def _hex(value: Any, path: str) -> bytes:
    if not isinstance(value, str) or not _HEX.fullmatch(value):
        raise _fail(path, f"expected a hex string with an even number of digits, got "
                          f"{shown(value)}", value)
    return bytes.fromhex(value)


def _open_type_node(parent: dict, member: str, path: str):
    """The type an open-type member holds, chosen by its sibling id (None: opaque bytes)."""
    if member == "value" and path == "value":
        if parent.get("messageId") == 20:
            return type_node("BasicSafetyMessage")
        raise _fail("messageId", f"{parent.get('messageId')!r} is not 20 "
                                 f"(BasicSafetyMessage), the only message v2vsim encodes",
                    parent.get("messageId"))
    if member == "partII-Value":
        part_id = parent.get("partII-Id")
        if part_id not in PART_II_TYPES:
            raise _fail(path.rsplit(".", 1)[0] + ".partII-Id",
                        f"{part_id!r} is not one of {sorted(PART_II_TYPES)}", part_id)
        return type_node(PART_II_TYPES[part_id])
    return None


def _from_json(node, value: Any, path: str) -> Any:
    if isinstance(node, per.Sequence):
        if not isinstance(value, dict):
            raise _fail(path, f"expected an object ({node.name}), got {shown(value)}", value)
        members = {m.name: m for m in [*node.root_members, *(node.additions or ())]}
        unknown = sorted(set(value) - set(members))
        if unknown:
            raise _fail(f"{path}.{unknown[0]}".lstrip("."),
                        f"unknown field; {node.name} has {', '.join(members)}", value)
        out = {}
        for key, item in value.items():
            member = members[key]
            sub = f"{path}.{key}".lstrip(".")
            if isinstance(member, per.OpenType) or type(member).__name__.endswith("OpenType"):
                inner = _open_type_node(value, key, sub)
                out[key] = _hex(item, sub) if inner is None else _from_json(inner, item, sub)
            else:
                out[key] = _from_json(member, item, sub)
        return out
    if isinstance(node, per.ArrayType):
        if not isinstance(value, list):
            raise _fail(path, f"expected a list, got {shown(value)}", value)
        return [_from_json(node.element_type, item, f"{path}[{i}]")
                for i, item in enumerate(value)]
    if isinstance(node, per.OctetString):
        return _hex(value, path)
    if isinstance(node, per.BitString):
        if (not isinstance(value, list) or len(value) != 2 or type(value[1]) is not int
                or value[1] < 0):
            raise _fail(path, f"expected [hex, number_of_bits], got {shown(value)}", value)
        data = _hex(value[0], path)
        if len(data) != (value[1] + 7) // 8:
            raise _fail(path, f"{len(data)} bytes of hex do not hold exactly {value[1]} bits",
                        value)
        return (data, value[1])
    return value


def raw_from_jsonable(value: Any) -> dict:
    """The raw tree of a JSON ``MessageFrame`` object (inverse of :func:`raw_to_jsonable`).

    Raises:
        J2735EncodeError: the object does not have the shape of a BSM MessageFrame.
    """
    return _from_json(type_node("MessageFrame"), value, "")


def _xer_element(type_name: str, tag: str, value: Any) -> ET.Element:
    xml = xer_specification().encode(type_name, value)
    element = ET.fromstring(xml)
    element.tag = tag
    return element


def raw_to_xer(frame: dict) -> str:
    """XER (XML) of a raw BSM frame, open types as the XER of the type they hold."""
    root = ET.Element("MessageFrame")
    ET.SubElement(root, "messageId").text = str(frame["messageId"])
    bsm = frame["value"]
    holder = ET.SubElement(ET.SubElement(root, "value"), "BasicSafetyMessage")
    holder.append(_xer_element("BSMcoreData", "coreData", bsm["coreData"]))
    if "partII" in bsm:
        parts = ET.SubElement(holder, "partII")
        for part in bsm["partII"]:
            content = ET.SubElement(parts, "PartIIcontent")
            ET.SubElement(content, "partII-Id").text = str(part["partII-Id"])
            name = PART_II_TYPES[part["partII-Id"]]
            ET.SubElement(content, "partII-Value").append(
                _xer_element(name, name, part["partII-Value"]))
    if "regional" in bsm:
        regional = ET.SubElement(holder, "regional")
        for ext in bsm["regional"]:
            item = ET.SubElement(regional, "RegionalExtension")
            ET.SubElement(item, "regionId").text = str(ext["regionId"])
            ET.SubElement(item, "regExtValue").text = ext["regExtValue"].hex().upper()
    return ET.tostring(root, encoding="unicode")
