"""The BSM in physical units: frozen dataclasses in SI, ``None`` where J2735 says unavailable.

:func:`from_raw` / :func:`to_raw` convert between these and the raw value tree of
:mod:`j2735.codec` (J2735 integers, open types decoded in place), through the scales of
:mod:`j2735.units`. What the SI model does not convert is kept in raw form (Special and
Supplemental Part II content, regional extensions, the path history's initial position and
GNSS status, the order of Part II entries and any repeated ones, bit string sizes), so
``to_raw(from_raw(t)) == t`` for every frame the codec accepts. :func:`to_jsonable` /
:func:`from_jsonable` give a JSON form.

Conventions: speeds [m/s], accelerations [m/s^2], yaw rate [deg/s], angles [deg] (headings
clockwise from north, steering and curvature positive to the right), lengths [m], times [s],
secMark [ms]. ENUMERATED values are their J2735 names (``None`` for ``unavailable``), BIT
STRINGs the tuple of names of their set bits in bit order (bits without a name in our
module are ``"bit<N>"``).

Path history points are in metres: ``north_m`` / ``east_m`` map the latitude / longitude
offsets (OffsetLL-B18, 1e-7 deg) linearly at the frame's latitude with the WGS-84 radii of
curvature (:func:`j2735.units.local_tangent_scales`), exactly invertible.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Callable

from . import units as U
from .errors import J2735DecodeError, J2735EncodeError, J2735Error, shown
from .jsonio import raw_from_jsonable, raw_to_jsonable
from .message_ids import BSM_MESSAGE_ID, PART_II_TYPES

__all__ = [
    "BasicSafetyMessage",
    "PositionalAccuracy",
    "AccelerationSet",
    "BrakeStatus",
    "VehicleSafety",
    "PathHistory",
    "PathPoint",
    "PathPrediction",
    "TRANSMISSION_STATES",
    "TRACTION_CONTROL_STATES",
    "ANTI_LOCK_BRAKE_STATES",
    "STABILITY_CONTROL_STATES",
    "BRAKE_BOOST_STATES",
    "AUXILIARY_BRAKE_STATES",
    "WHEEL_BRAKE_BITS",
    "EVENT_FLAG_BITS",
    "EXTERIOR_LIGHT_BITS",
    "from_raw",
    "to_raw",
    "to_jsonable",
    "from_jsonable",
]

BitString = tuple[bytes, int]
"""A raw BIT STRING: its bytes (bits MSB-first, zero padding) and its number of bits."""

# ENUMERATED names in value order and BIT STRING names in bit order, as in asn/J2735-BSM.asn.
TRANSMISSION_STATES = ("neutral", "park", "forwardGears", "reverseGears", "reserved1",
                       "reserved2", "reserved3", "unavailable")
"""TransmissionState names."""
TRACTION_CONTROL_STATES = ("unavailable", "off", "on", "engaged")
"""TractionControlStatus names."""
ANTI_LOCK_BRAKE_STATES = ("unavailable", "off", "on", "engaged")
"""AntiLockBrakeStatus names."""
STABILITY_CONTROL_STATES = ("unavailable", "off", "on", "engaged")
"""StabilityControlStatus names."""
BRAKE_BOOST_STATES = ("unavailable", "off", "on")
"""BrakeBoostApplied names."""
AUXILIARY_BRAKE_STATES = ("unavailable", "off", "on", "reserved")
"""AuxiliaryBrakeStatus names."""
WHEEL_BRAKE_BITS = ("unavailable", "leftFront", "leftRear", "rightFront", "rightRear")
"""BrakeAppliedStatus bit names (SIZE 5)."""
EVENT_FLAG_BITS = ("eventHazardLights", "eventStopLineViolation", "eventABSactivated",
                   "eventTractionControlLoss", "eventStabilityControlactivated",
                   "eventHazardousMaterials", "eventReserved1", "eventHardBraking",
                   "eventLightsChanged", "eventWipersChanged", "eventFlatTire",
                   "eventDisabledVehicle", "eventAirBagDeployment", "eventJackKnife")
"""VehicleEventFlags bit names (root SIZE 13; eventJackKnife is the 2024 14th bit)."""
EXTERIOR_LIGHT_BITS = ("lowBeamHeadlightsOn", "highBeamHeadlightsOn", "leftTurnSignalOn",
                       "rightTurnSignalOn", "hazardSignalOn", "automaticLightControlOn",
                       "daytimeRunningLightsOn", "fogLightOn", "parkingLightsOn")
"""ExteriorLights bit names (root SIZE 9)."""

_VSE = f"partII.{PART_II_TYPES[0]}"
_EVENTS_PATH, _LIGHTS_PATH = f"{_VSE}.events", f"{_VSE}.lights"
_HISTORY_PATH, _PREDICTION_PATH = f"{_VSE}.pathHistory", f"{_VSE}.pathPrediction"
_GNSS_PATH = f"{_HISTORY_PATH}.currGNSSstatus"
_EVENTS_ROOT, _LIGHTS_ROOT = 13, 9
_SPEED_UNAV, _COARSE_UNAV = U.PATH_SPEED.unavailable, U.COARSE_HEADING.unavailable
_OFFSET_UNAV = U.LAT_OFFSET.unavailable
_EXPLICIT = ("speed", "heading")


# ================================================================================ the model
@dataclass(frozen=True, slots=True, kw_only=True)
class PositionalAccuracy:
    """Error ellipse of the position at one standard deviation (PositionalAccuracy)."""

    semi_major_m: float | None = None
    """Semi-major axis [m], 0.05 m steps; 12.7 means 12.7 m or more; ``None`` unavailable."""
    semi_minor_m: float | None = None
    """Semi-minor axis [m], as ``semi_major_m``."""
    orientation_deg: float | None = None
    """Orientation of the semi-major axis [deg] clockwise from true north; ``None``
    unavailable."""


@dataclass(frozen=True, slots=True, kw_only=True)
class AccelerationSet:
    """AccelerationSet4Way in SI."""

    lon_mps2: float | None = None
    """Longitudinal acceleration [m/s^2], forward positive; +/-20 means that or beyond."""
    lat_mps2: float | None = None
    """Lateral acceleration [m/s^2]; +/-20 means that or beyond."""
    vert_mps2: float | None = None
    """Vertical acceleration [m/s^2] (J2735 counts 0.02 g, g = 9.80665 m/s^2); saturates
    below -2.52 g and above 2.54 g."""
    yaw_rate_dps: float
    """Yaw rate [deg/s]; J2735 has no unavailable value for it."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BrakeStatus:
    """BrakeSystemStatus; the defaults all mean "unavailable"."""

    wheel_brakes: tuple[str, ...] = ("unavailable",)
    """Set bits of BrakeAppliedStatus (:data:`WHEEL_BRAKE_BITS`), in bit order; ``()`` is
    "no wheel braking"."""
    traction: str | None = None
    """TractionControlStatus name, ``None`` for unavailable."""
    abs: str | None = None
    """AntiLockBrakeStatus name, ``None`` for unavailable."""
    scs: str | None = None
    """StabilityControlStatus name, ``None`` for unavailable."""
    brake_boost: str | None = None
    """BrakeBoostApplied name, ``None`` for unavailable."""
    aux_brakes: str | None = None
    """AuxiliaryBrakeStatus name, ``None`` for unavailable."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PathPoint:
    """One PathHistoryPoint, relative to the message's own position and time.

    ``None`` means the offset was sent as unavailable; for the OPTIONAL members it also
    means absent, unless the member is named in ``explicit_unavailable``.
    """

    north_m: float | None = None
    """Latitude offset as metres north [m] (linear at the frame's latitude); ``None`` when
    unavailable or when the frame's latitude is unavailable (see ``offsets_raw``)."""
    east_m: float | None = None
    """Longitude offset as metres east [m], as ``north_m``."""
    up_m: float | None = None
    """Elevation offset [m] (VertOffset-B12, 0.1 m); +/-204.7 means that or beyond."""
    age_s: float | None = None
    """Time offset [s] back from the message time (TimeOffset, 0.01 s); 655.34 means that
    or more."""
    speed_mps: float | None = None
    """Speed [m/s] at the point (OPTIONAL)."""
    accuracy: PositionalAccuracy | None = None
    """Position accuracy at the point (OPTIONAL)."""
    heading_deg: float | None = None
    """CoarseHeading [deg] clockwise from north, 1.5 deg steps (OPTIONAL)."""
    offsets_raw: tuple[int, int] | None = None
    """Raw ``(latOffset, lonOffset)`` counts [1e-7 deg], set by :func:`from_raw` only when
    the frame's latitude is unavailable, so they cannot be mapped to metres; when set,
    :func:`to_raw` sends them as they are."""
    explicit_unavailable: tuple[str, ...] = ()
    """OPTIONAL members (``"speed"``, ``"heading"``) sent with their unavailable value
    rather than left out; kept so that the frame re-encodes unchanged."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PathHistory:
    """PathHistory: the breadcrumbs, newest first."""

    points: tuple[PathPoint, ...]
    """crumbData, 1 to 23 points."""
    initial_position: dict[str, Any] | None = field(default=None, metadata={"raw": "ipos"})
    """initialPosition as its raw FullPositionVector tree (J2735 units), or ``None``."""
    gnss_status: BitString | None = None
    """currGNSSstatus as its raw GNSSstatus bit string, or ``None``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PathPrediction:
    """PathPrediction: the sender's predicted path as a circle."""

    radius_m: float | None = None
    """Radius of curvature [m], positive curving to the right, 0.1 m steps, capped at
    -3276.7 / +3276.6; ``None`` means a straight path."""
    confidence_pct: float
    """Confidence [%] in 0.5 % steps."""


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleSafety:
    """VehicleSafetyExtensions (Part II id 0); ``None`` members are absent."""

    events: tuple[str, ...] | None = None
    """Set VehicleEventFlags (:data:`EVENT_FLAG_BITS`), in bit order."""
    events_nbits: int | None = None
    """Number of bits of ``events`` when not the canonical size (``None``: 13, or up to the
    last set bit, e.g. 14 with eventJackKnife). UPER always sends the canonical size, so
    only hand-made raw trees need it."""
    path_history: PathHistory | None = None
    """Recent path."""
    path_prediction: PathPrediction | None = None
    """Predicted path."""
    lights: tuple[str, ...] | None = None
    """Set ExteriorLights (:data:`EXTERIOR_LIGHT_BITS`), in bit order."""
    lights_nbits: int | None = None
    """Number of bits of ``lights`` when not the canonical size (``None``: 9, or up to the
    last set bit)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BasicSafetyMessage:
    """A BSM in SI units, ``None`` for each field's unavailable value.

    The raw parts (``special``, ``supplemental``, ``regional``, and the path history's
    ``initial_position``) are copied in and out, so a message never shares mutable state
    with a raw tree; do not mutate them (the dataclass is frozen, they are not). A message
    holding raw parts is not hashable.
    """

    msg_cnt: int
    """MsgCount, 0..127."""
    temporary_id: bytes
    """TemporaryID, 4 bytes."""
    sec_mark_ms: int | None = None
    """Milliseconds within the UTC minute [ms] (60000..65534 leap second / reserved)."""
    lat_deg: float | None = None
    """Latitude [deg], WGS-84, 1e-7 deg steps."""
    lon_deg: float | None = None
    """Longitude [deg], 1e-7 deg steps; -180 is sent as +180."""
    elevation_m: float | None = None
    """Elevation [m] above the WGS-84 ellipsoid, 0.1 m steps; saturates below -409.5 and
    above 6143.9."""
    accuracy: PositionalAccuracy = PositionalAccuracy()
    """Position accuracy."""
    transmission: str | None = None
    """TransmissionState name (:data:`TRANSMISSION_STATES`), ``None`` for unavailable."""
    speed_mps: float | None = None
    """Speed [m/s], 0.02 m/s steps; 163.8 means that or more."""
    heading_deg: float | None = None
    """Heading [deg] clockwise from true north, 0.0125 deg steps, in [0, 360)."""
    steering_wheel_angle_deg: float | None = None
    """Steering wheel angle [deg], positive to the right, 1.5 deg steps; +/-189 means that
    or beyond."""
    accel: AccelerationSet
    """Accelerations and yaw rate."""
    brakes: BrakeStatus = BrakeStatus()
    """Brake system status."""
    width_m: float
    """Vehicle width [m], 0.01 m steps (no unavailable value: 0 is sent as 0)."""
    length_m: float
    """Vehicle length [m], 0.01 m steps (no unavailable value: 0 is sent as 0)."""
    safety: VehicleSafety | None = None
    """VehicleSafetyExtensions (Part II id 0), or ``None`` when absent."""
    special: dict[str, Any] | None = field(default=None, metadata={"raw": "special"})
    """SpecialVehicleExtensions (Part II id 1) as its raw tree, or ``None``."""
    supplemental: dict[str, Any] | None = field(default=None,
                                                metadata={"raw": "supplemental"})
    """SupplementalVehicleExtensions (Part II id 2) as its raw tree, or ``None``."""
    regional: list[dict[str, Any]] | None = field(default=None, metadata={"raw": "regional"})
    """The message's regional extensions as raw ``{"regionId", "regExtValue"}`` dicts."""
    part_ii_repeats: tuple[dict[str, Any], ...] = field(default=(),
                                                        metadata={"raw": "partII"})
    """Raw ``{"partII-Id", "partII-Value"}`` entries whose id came earlier in the same frame
    (the schema allows repeats; only the first of each id is converted), in frame order."""
    part_ii_order: tuple[int, ...] = ()
    """partII-Id values in the order the frame carried them, repeats included, when that is
    not each id once ascending; ``()`` sends the parts in ascending id order, then the
    repeats."""


# ===================================================================== fast constructors
# The generated __init__ of a frozen dataclass stores each field with object.__setattr__,
# about 150 ns a field: more than all the conversions of a path history point. from_raw
# builds the objects it makes per point or per frame by storing into their slots through
# the slot descriptors instead, in a third of the time; the objects are the same.
def _slot_setters(cls: type, names: tuple[str, ...]) -> tuple[Callable[[Any, Any], None], ...]:
    """The slot setters of frozen slotted dataclass ``cls`` for fields ``names``, which must
    be all of its fields, each once (``cls`` has no ``__post_init__`` to run)."""
    if sorted(names) != sorted(f.name for f in dataclasses.fields(cls)) or hasattr(
            cls, "__post_init__"):
        raise TypeError(f"{cls.__name__}: name each field once")
    return tuple(getattr(cls, name).__set__ for name in names)


_ACCURACY_SLOTS = _slot_setters(PositionalAccuracy,
                                ("semi_major_m", "semi_minor_m", "orientation_deg"))
_ACCEL_SLOTS = _slot_setters(AccelerationSet,
                             ("lon_mps2", "lat_mps2", "vert_mps2", "yaw_rate_dps"))
_SAFETY_SLOTS = _slot_setters(VehicleSafety, (
    "events", "events_nbits", "path_history", "path_prediction", "lights", "lights_nbits"))
_POINT_SLOTS = _slot_setters(PathPoint, (
    "north_m", "east_m", "up_m", "age_s", "speed_mps", "accuracy", "heading_deg",
    "offsets_raw", "explicit_unavailable"))
_BSM_SLOTS = _slot_setters(BasicSafetyMessage, (
    "msg_cnt", "temporary_id", "sec_mark_ms", "lat_deg", "lon_deg", "elevation_m", "accuracy",
    "transmission", "speed_mps", "heading_deg", "steering_wheel_angle_deg", "accel", "brakes",
    "width_m", "length_m", "safety", "special", "supplemental", "regional", "part_ii_repeats",
    "part_ii_order"))


def _new_accuracy(semi_major_m: float | None, semi_minor_m: float | None,
                  orientation_deg: float | None) -> PositionalAccuracy:
    """``PositionalAccuracy(semi_major_m=semi_major_m, ...)``, fast."""
    set_major, set_minor, set_orientation = _ACCURACY_SLOTS
    acc = object.__new__(PositionalAccuracy)
    set_major(acc, semi_major_m)
    set_minor(acc, semi_minor_m)
    set_orientation(acc, orientation_deg)
    return acc


def _new_accel(lon_mps2: float | None, lat_mps2: float | None, vert_mps2: float | None,
               yaw_rate_dps: float) -> AccelerationSet:
    """``AccelerationSet(lon_mps2=lon_mps2, ...)``, fast."""
    set_lon, set_lat, set_vert, set_yaw = _ACCEL_SLOTS
    accel = object.__new__(AccelerationSet)
    set_lon(accel, lon_mps2)
    set_lat(accel, lat_mps2)
    set_vert(accel, vert_mps2)
    set_yaw(accel, yaw_rate_dps)
    return accel


def _new_safety(events: tuple[str, ...] | None, events_nbits: int | None,
                path_history: PathHistory | None, path_prediction: PathPrediction | None,
                lights: tuple[str, ...] | None, lights_nbits: int | None) -> VehicleSafety:
    """``VehicleSafety(events=events, ...)``, fast."""
    set_events, set_events_nbits, set_history, set_prediction, set_lights, set_lights_nbits = (
        _SAFETY_SLOTS)
    safety = object.__new__(VehicleSafety)
    set_events(safety, events)
    set_events_nbits(safety, events_nbits)
    set_history(safety, path_history)
    set_prediction(safety, path_prediction)
    set_lights(safety, lights)
    set_lights_nbits(safety, lights_nbits)
    return safety


def _new_point(north_m: float | None, east_m: float | None, up_m: float | None,
               age_s: float | None, speed_mps: float | None,
               accuracy: PositionalAccuracy | None, heading_deg: float | None,
               offsets_raw: tuple[int, int] | None, explicit_unavailable: tuple[str, ...]
               ) -> PathPoint:
    """``PathPoint(north_m=north_m, ...)``, fast."""
    (set_north, set_east, set_up, set_age, set_speed, set_accuracy, set_heading, set_offsets,
     set_explicit) = _POINT_SLOTS
    point = object.__new__(PathPoint)
    set_north(point, north_m)
    set_east(point, east_m)
    set_up(point, up_m)
    set_age(point, age_s)
    set_speed(point, speed_mps)
    set_accuracy(point, accuracy)
    set_heading(point, heading_deg)
    set_offsets(point, offsets_raw)
    set_explicit(point, explicit_unavailable)
    return point


def _new_bsm(msg_cnt: int, temporary_id: bytes, sec_mark_ms: int | None,
             lat_deg: float | None, lon_deg: float | None, elevation_m: float | None,
             accuracy: PositionalAccuracy, transmission: str | None, speed_mps: float | None,
             heading_deg: float | None, steering_wheel_angle_deg: float | None,
             accel: AccelerationSet, brakes: BrakeStatus, width_m: float, length_m: float,
             safety: VehicleSafety | None, special: dict | None, supplemental: dict | None,
             regional: list | None, part_ii_repeats: tuple[dict, ...],
             part_ii_order: tuple[int, ...]) -> BasicSafetyMessage:
    """``BasicSafetyMessage(msg_cnt=msg_cnt, ...)``, fast."""
    (set_msg_cnt, set_id, set_sec_mark, set_lat, set_lon, set_elevation, set_accuracy,
     set_transmission, set_speed, set_heading, set_angle, set_accel, set_brakes, set_width,
     set_length, set_safety, set_special, set_supplemental, set_regional, set_repeats,
     set_order) = _BSM_SLOTS
    bsm = object.__new__(BasicSafetyMessage)
    set_msg_cnt(bsm, msg_cnt)
    set_id(bsm, temporary_id)
    set_sec_mark(bsm, sec_mark_ms)
    set_lat(bsm, lat_deg)
    set_lon(bsm, lon_deg)
    set_elevation(bsm, elevation_m)
    set_accuracy(bsm, accuracy)
    set_transmission(bsm, transmission)
    set_speed(bsm, speed_mps)
    set_heading(bsm, heading_deg)
    set_angle(bsm, steering_wheel_angle_deg)
    set_accel(bsm, accel)
    set_brakes(bsm, brakes)
    set_width(bsm, width_m)
    set_length(bsm, length_m)
    set_safety(bsm, safety)
    set_special(bsm, special)
    set_supplemental(bsm, supplemental)
    set_regional(bsm, regional)
    set_repeats(bsm, part_ii_repeats)
    set_order(bsm, part_ii_order)
    return bsm


# ============================================================================ raw helpers
# Hot paths build no field paths: messages are formatted only when something fails. Path
# history points are converted under their un-indexed path (``crumbData.latOffset``); the
# loop over the points inserts the index into the error (:func:`_at_point`).
def _copy(value: Any) -> Any:
    """A copy of a raw tree's dicts and lists (leaves are immutable)."""
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


class _Members:
    """The member names a raw SEQUENCE may carry, in schema order, and those it must carry."""

    __slots__ = ("names", "required", "_allowed", "_needed")

    def __init__(self, names: tuple[str, ...], required: tuple[str, ...] | None = None) -> None:
        self.names = names
        self.required = names if required is None else required
        self._allowed = frozenset(names)
        self._needed = frozenset(self.required)

    def fits(self, raw: Any) -> bool:
        """Whether ``raw`` is a dict with only allowed and all required members."""
        if isinstance(raw, dict):
            keys = raw.keys()
            return keys == self._needed or (keys <= self._allowed and keys >= self._needed)
        return False

    def check(self, raw: Any, path: str) -> dict:
        """``raw`` itself when it :meth:`fits`; else the :class:`J2735DecodeError` naming the
        first unexpected member (in ``raw``'s order) or else the first missing one."""
        if isinstance(raw, dict):  # fits(), inline
            keys = raw.keys()
            if keys == self._needed or (keys <= self._allowed and keys >= self._needed):
                return raw
        else:
            raise J2735DecodeError(f"{path}: expected a mapping, got {shown(raw)}", field=path)
        for key in raw:
            if key not in self.names:
                raise J2735DecodeError(f"{path}.{key}: unexpected member; expected "
                                       f"{', '.join(self.names)}", field=f"{path}.{key}")
        for key in self.required:
            if key not in raw:
                raise J2735DecodeError(f"{path}.{key}: missing", field=f"{path}.{key}")
        raise AssertionError("unreachable")  # pragma: no cover


def _at_point(exc: J2735Error, i: int) -> J2735Error:
    """``exc``, raised for a path history point under its un-indexed path, naming point ``i``
    (``crumbData.timeOffset`` becomes ``crumbData[3].timeOffset``)."""
    indexed = f"{U.PATH_POINT}[{i}]"
    message, field = str(exc), exc.field
    if message.startswith(U.PATH_POINT):
        message = indexed + message[len(U.PATH_POINT):]
    if field.startswith(U.PATH_POINT):
        field = indexed + field[len(U.PATH_POINT):]
    if isinstance(exc, J2735EncodeError):
        return J2735EncodeError(message, field=field, value=exc.value)
    return J2735DecodeError(message, field=field,
                            bit_offset=getattr(exc, "bit_offset", None))


def _enum_from_raw(value: Any, names: tuple[str, ...], path: str) -> str | None:
    if value.__class__ is str and value in names:  # the fast path
        return None if value == "unavailable" else value
    if not isinstance(value, str) or value not in names:
        raise J2735DecodeError(f"{path}: {value!r} is not one of {', '.join(names)}",
                               field=path)
    return None if value == "unavailable" else value


def _enum_to_raw(value: Any, names: tuple[str, ...], path: str) -> str:
    if value is None:
        return "unavailable"
    if value.__class__ is str and value != "unavailable" and value in names:  # the fast path
        return value
    if not isinstance(value, str) or value not in names or value == "unavailable":
        hint = " (use None for unavailable)" if value == "unavailable" else ""
        allowed = ", ".join(n for n in names if n != "unavailable")
        raise J2735EncodeError(f"{path}: {shown(value)} is not one of {allowed} or None{hint}",
                               field=path, value=value)
    return value


def _bits_from_raw(value: Any, names: tuple[str, ...], path: str,
                   size: int | None = None) -> tuple[tuple[str, ...], int, list[int]]:
    """Names of the set bits of a raw BIT STRING, its number of bits and the set bits."""
    if (not isinstance(value, tuple) or len(value) != 2 or not isinstance(value[0], bytes)
            or type(value[1]) is not int or len(value[0]) != (value[1] + 7) // 8
            or value[1] < 0):
        raise J2735DecodeError(f"{path}: expected (bytes, number_of_bits), got {shown(value)}",
                               field=path)
    data, nbits = value
    if size is not None and nbits != size:
        raise J2735DecodeError(f"{path}: {nbits} bits, expected {size}", field=path)
    word = int.from_bytes(data, "big")
    pad = 8 * len(data) - nbits
    if word & ((1 << pad) - 1):
        raise J2735DecodeError(f"{path}: non-zero padding bits in {data.hex()}", field=path)
    word >>= pad
    set_bits = []
    while word:  # the set bits, first (most significant) first
        top = word.bit_length() - 1
        set_bits.append(nbits - 1 - top)
        word ^= 1 << top
    return (tuple(names[i] if i < len(names) else f"bit{i}" for i in set_bits), nbits,
            set_bits)


def _bit_indices(set_names: Any, names: tuple[str, ...], path: str) -> list[int]:
    if isinstance(set_names, (str, bytes)) or not isinstance(set_names, (tuple, list)):
        raise J2735EncodeError(f"{path}: expected a tuple of bit names, got {shown(set_names)}",
                               field=path, value=set_names)
    out = []
    for name in set_names:
        if isinstance(name, str) and name in names:
            out.append(names.index(name))
        elif (isinstance(name, str) and name.startswith("bit") and name[3:].isdigit()
              and int(name[3:]) >= len(names)):
            out.append(int(name[3:]))
        else:
            raise J2735EncodeError(f"{path}: {name!r} is not a bit name; expected "
                                   f"{', '.join(names)} (or bit<N> for N >= {len(names)})",
                                   field=path, value=name)
    return out


def _default_nbits(indices: list[int], root: int) -> int:
    return max(root, max(indices, default=-1) + 1)


def _bits_to_raw(indices: list[int], nbits: int, path: str) -> BitString:
    if type(nbits) is not int or nbits < 1 or any(i >= nbits for i in indices):
        raise J2735EncodeError(f"{path}: {nbits!r} bits cannot hold bit(s) "
                               f"{sorted(indices)}", field=path, value=nbits)
    pad = -nbits % 8
    word = sum(1 << (nbits - 1 - i) for i in set(indices)) << pad
    return word.to_bytes((nbits + pad) // 8, "big"), nbits


def _check_bitstring(value: Any, path: str, size: int) -> BitString:
    try:
        _bits_from_raw(value, (), path, size)
    except J2735DecodeError as exc:
        raise J2735EncodeError(str(exc), field=path, value=value) from None
    return value


def _octets_to_raw(value: Any, size: int, path: str) -> bytes:
    if not isinstance(value, (bytes, bytearray, memoryview)) or len(value) != size:
        raise J2735EncodeError(f"{path}: {shown(value)} is not {size} bytes", field=path,
                               value=value)
    return bytes(value)


_WHEELS = "coreData.brakes.wheelBrakes"
# Every BrakeAppliedStatus both ways: its 32 raw values and their names in bit order.
_WHEEL_BRAKES_SI: dict[BitString, tuple[str, ...]] = {}
for _word in range(32):
    _raw = _bits_to_raw([i for i in range(5) if _word >> i & 1], 5, _WHEELS)
    _WHEEL_BRAKES_SI[_raw] = _bits_from_raw(_raw, WHEEL_BRAKE_BITS, _WHEELS, 5)[0]
_WHEEL_BRAKES_RAW = {names: raw for raw, names in _WHEEL_BRAKES_SI.items()}
del _word, _raw


def _lookup(table: dict, key: Any) -> Any:
    """``table[key]``, or ``None`` where ``key`` is not in it (or cannot be: unhashable)."""
    try:
        return table.get(key)
    except TypeError:
        return None


def _wheel_brakes_from_raw(value: Any) -> tuple[str, ...]:
    """Names of the set BrakeAppliedStatus bits of a raw ``(bytes, 5)`` bit string."""
    if (value.__class__ is tuple and len(value) == 2 and value[0].__class__ is bytes
            and value[1].__class__ is int and value in _WHEEL_BRAKES_SI):
        return _WHEEL_BRAKES_SI[value]  # (the class checks keep out equal 5.0, memoryview)
    return _bits_from_raw(value, WHEEL_BRAKE_BITS, _WHEELS, 5)[0]


# ======================================================================== raw -> SI model
_ACCURACY = _Members(("semiMajor", "semiMinor", "orientation"))
_POINT = _Members(("latOffset", "lonOffset", "elevationOffset", "timeOffset", "speed",
                   "posAccuracy", "heading"),
                  ("latOffset", "lonOffset", "elevationOffset", "timeOffset"))
_CORE_ACCURACY = (U.SEMI_MAJOR, U.SEMI_MINOR, U.ORIENTATION)
_PATH_ACCURACY = (U.PATH_SEMI_MAJOR, U.PATH_SEMI_MINOR, U.PATH_ORIENTATION)
_POINT_ACCURACY = f"{U.PATH_POINT}.posAccuracy"
_POINT_REQUIRED = frozenset(_POINT.required)
_SAFETY = _Members(("events", "pathHistory", "pathPrediction", "lights"), ())
_HISTORY = _Members(("initialPosition", "currGNSSstatus", "crumbData"), ("crumbData",))
_PREDICTION = _Members(("radiusOfCurve", "confidence"))
_FRAME = _Members(("messageId", "value"))
_VALUE = _Members(("coreData", "partII", "regional"), ("coreData",))
_CORE = _Members(("msgCnt", "id", "secMark", "lat", "long", "elev", "accuracy", "transmission",
                  "speed", "heading", "angle", "accelSet", "brakes", "size"))
_ACCEL = _Members(("long", "lat", "vert", "yaw"))
_BRAKES = _Members(("wheelBrakes", "traction", "abs", "scs", "brakeBoost", "auxBrakes"))
_SIZE = _Members(("width", "length"))
_PART = _Members(("partII-Id", "partII-Value"))


def _accuracy_from_raw(raw: Any, path: str, scales: tuple[U.Scale, ...]) -> PositionalAccuracy:
    """PositionalAccuracy of a raw one at ``path``; ``scales`` (major, minor, orientation)
    are the members' scales, whose paths the messages name."""
    raw = _ACCURACY.check(raw, path)
    major, minor, orient = scales
    return _new_accuracy(major.to_si(raw["semiMajor"]), minor.to_si(raw["semiMinor"]),
                         orient.to_si(raw["orientation"]))


def _point_from_raw(raw: Any, tangent: U.LocalTangent | None) -> PathPoint:
    """PathPoint of a raw PathHistoryPoint; ``tangent`` maps its offsets to metres at the
    frame's latitude (``None``: that latitude is unavailable). Errors name the un-indexed
    path (``crumbData.latOffset``)."""
    if raw.__class__ is not dict or raw.keys() != _POINT_REQUIRED:  # not just the 4 required
        raw = _POINT.check(raw, U.PATH_POINT)
    lat_c, lon_c = raw["latOffset"], raw["lonOffset"]
    offsets_raw = None
    if tangent is None:
        U.LAT_OFFSET.to_si(lat_c)  # range checks only
        U.LON_OFFSET.to_si(lon_c)
        north = east = None
        if (lat_c, lon_c) != (_OFFSET_UNAV, _OFFSET_UNAV):
            offsets_raw = (lat_c, lon_c)
    else:
        north, east = tangent.to_metres(lat_c, lon_c)
    bare = len(raw) == 4  # no OPTIONAL member
    explicit = () if bare else tuple(
        k for k, unav in (("speed", _SPEED_UNAV), ("heading", _COARSE_UNAV))
        if raw.get(k, None) == unav)
    up_m = U.ELEVATION_OFFSET.to_si(raw["elevationOffset"])
    age_s = U.TIME_OFFSET.to_si(raw["timeOffset"])
    if bare:
        return _new_point(north, east, up_m, age_s, None, None, None, offsets_raw, ())
    return _new_point(
        north, east, up_m, age_s,
        U.PATH_SPEED.to_si(raw["speed"]) if "speed" in raw else None,
        _accuracy_from_raw(raw["posAccuracy"], _POINT_ACCURACY, _PATH_ACCURACY)
        if "posAccuracy" in raw else None,
        U.COARSE_HEADING.to_si(raw["heading"]) if "heading" in raw else None,
        offsets_raw, explicit)


def _each_point(convert, items, frame_lat: float | None) -> list:
    """``convert(item, tangent)`` of every path point, metres mapped at ``frame_lat`` [deg].

    The fast pass names no point; when it fails, the points are converted again one by one
    so that the error names the one at fault (``crumbData[3]``).
    """
    tangent = None if frame_lat is None else U.LocalTangent(frame_lat)
    try:
        return [convert(item, tangent) for item in items]
    except J2735Error:
        for i, item in enumerate(items):
            try:
                convert(item, tangent)
            except J2735Error as exc:
                raise _at_point(exc, i) from None
        raise


def _points_from_raw(crumbs: list, frame_lat: float | None) -> tuple[PathPoint, ...]:
    """The PathPoints of crumbData, offsets in metres at latitude ``frame_lat`` [deg]."""
    return tuple(_each_point(_point_from_raw, crumbs, frame_lat))


def _safety_from_raw(raw: Any, frame_lat: float | None) -> VehicleSafety:
    raw = _SAFETY.check(raw, _VSE)
    events = events_nbits = lights = lights_nbits = history = prediction = None
    if "events" in raw:
        events, n, idx = _bits_from_raw(raw["events"], EVENT_FLAG_BITS, _EVENTS_PATH)
        events_nbits = None if n == _default_nbits(idx, _EVENTS_ROOT) else n
    if "lights" in raw:
        lights, n, idx = _bits_from_raw(raw["lights"], EXTERIOR_LIGHT_BITS, _LIGHTS_PATH)
        lights_nbits = None if n == _default_nbits(idx, _LIGHTS_ROOT) else n
    if "pathHistory" in raw:
        ph = _HISTORY.check(raw["pathHistory"], _HISTORY_PATH)
        crumbs = ph["crumbData"]
        if not isinstance(crumbs, list):
            raise J2735DecodeError(f"{_HISTORY_PATH}.crumbData: expected a list, got "
                                   f"{shown(crumbs)}", field=f"{_HISTORY_PATH}.crumbData")
        gnss = None
        if "currGNSSstatus" in ph:
            _bits_from_raw(ph["currGNSSstatus"], (), _GNSS_PATH, 8)
            gnss = ph["currGNSSstatus"]
        history = PathHistory(
            points=_points_from_raw(crumbs, frame_lat),
            initial_position=_copy(ph["initialPosition"]) if "initialPosition" in ph else None,
            gnss_status=gnss)
    if "pathPrediction" in raw:
        pp = _PREDICTION.check(raw["pathPrediction"], _PREDICTION_PATH)
        prediction = PathPrediction(radius_m=U.RADIUS_OF_CURVE.to_si(pp["radiusOfCurve"]),
                                    confidence_pct=U.CONFIDENCE.to_si(pp["confidence"]))
    return _new_safety(events, events_nbits, history, prediction, lights, lights_nbits)


_NO_BRAKES = BrakeStatus()
"""The all-unavailable BrakeStatus (the field's default): nearly every real frame's."""


def _brakes_from_raw(wheel: tuple[str, ...], raw: dict) -> BrakeStatus:
    """BrakeStatus of the raw BrakeSystemStatus members, its wheel brakes already named."""
    traction = _enum_from_raw(raw["traction"], TRACTION_CONTROL_STATES,
                              "coreData.brakes.traction")
    abs_ = _enum_from_raw(raw["abs"], ANTI_LOCK_BRAKE_STATES, "coreData.brakes.abs")
    scs = _enum_from_raw(raw["scs"], STABILITY_CONTROL_STATES, "coreData.brakes.scs")
    boost = _enum_from_raw(raw["brakeBoost"], BRAKE_BOOST_STATES, "coreData.brakes.brakeBoost")
    aux = _enum_from_raw(raw["auxBrakes"], AUXILIARY_BRAKE_STATES, "coreData.brakes.auxBrakes")
    if wheel == _NO_BRAKES.wheel_brakes and traction is abs_ is scs is boost is aux is None:
        return _NO_BRAKES  # frozen and immutable: one instance serves every frame
    return BrakeStatus(wheel_brakes=wheel, traction=traction, abs=abs_, scs=scs,
                       brake_boost=boost, aux_brakes=aux)


def _part_from_raw(part: Any, i: int) -> tuple[int, dict]:
    """``(partII-Id, partII-Value)`` of Part II entry ``i``, checked."""
    if not _PART.fits(part):
        _PART.check(part, f"value.partII[{i}]")
    pid, content = part["partII-Id"], part["partII-Value"]
    if type(pid) is not int or pid not in PART_II_TYPES:
        path = f"value.partII[{i}]"
        raise J2735DecodeError(f"{path}.partII-Id: {pid!r} is not one of "
                               f"{sorted(PART_II_TYPES)}", field=f"{path}.partII-Id")
    if not isinstance(content, dict):
        path = f"value.partII[{i}]"
        raise J2735DecodeError(f"{path}.partII-Value: expected the decoded "
                               f"{PART_II_TYPES[pid]}, got {shown(content)}",
                               field=f"{path}.partII-Value")
    return pid, content


def from_raw(frame: dict) -> BasicSafetyMessage:
    """The SI model of a raw BSM ``MessageFrame`` tree (open types decoded in place).

    Raises:
        J2735DecodeError: the tree is not a BSM frame of our module (wrong messageId,
            unknown or missing member, count out of range, undecoded or repeated Part II).
    """
    frame = _FRAME.check(frame, "frame")
    if frame["messageId"] != BSM_MESSAGE_ID:
        raise J2735DecodeError(f"messageId: {frame['messageId']!r} is not {BSM_MESSAGE_ID} "
                               f"(BasicSafetyMessage)", field="messageId")
    value = _VALUE.check(frame["value"], "value")
    core = _CORE.check(value["coreData"], "coreData")
    temporary_id = core["id"]
    if not isinstance(temporary_id, bytes) or len(temporary_id) != 4:
        raise J2735DecodeError(f"coreData.id: {shown(temporary_id)} is not 4 bytes",
                               field="coreData.id")
    lat = U.LATITUDE.to_si(core["lat"])
    accel = _ACCEL.check(core["accelSet"], "coreData.accelSet")
    brakes = _BRAKES.check(core["brakes"], "coreData.brakes")
    size = _SIZE.check(core["size"], "coreData.size")
    wheel = _wheel_brakes_from_raw(brakes["wheelBrakes"])

    safety = special = supplemental = None
    order: list[int] = []
    repeats: list[dict] = []
    if "partII" in value:
        parts = value["partII"]
        if not isinstance(parts, list) or not parts:
            raise J2735DecodeError(f"value.partII: expected a list of 1 to 8 entries, got "
                                   f"{shown(parts)}", field="value.partII")
        for i, part in enumerate(parts):
            pid, content = _part_from_raw(part, i)
            seen = pid in order
            order.append(pid)
            if seen:
                repeats.append(_copy(part))
            elif pid == 0:
                safety = _safety_from_raw(content, lat)
            elif pid == 1:
                special = _copy(content)
            else:
                supplemental = _copy(content)

    return _new_bsm(
        U.MSG_COUNT.to_si(core["msgCnt"]),
        temporary_id,
        U.SEC_MARK.to_si(core["secMark"]),
        lat,
        U.LONGITUDE.to_si(core["long"]),
        U.ELEVATION.to_si(core["elev"]),
        _accuracy_from_raw(core["accuracy"], "coreData.accuracy", _CORE_ACCURACY),
        _enum_from_raw(core["transmission"], TRANSMISSION_STATES, "coreData.transmission"),
        U.SPEED.to_si(core["speed"]),
        U.HEADING.to_si(core["heading"]),
        U.STEERING_WHEEL_ANGLE.to_si(core["angle"]),
        _new_accel(U.ACCEL_LONG.to_si(accel["long"]), U.ACCEL_LAT.to_si(accel["lat"]),
                   U.ACCEL_VERT.to_si(accel["vert"]), U.YAW_RATE.to_si(accel["yaw"])),
        _brakes_from_raw(wheel, brakes),
        U.VEHICLE_WIDTH.to_si(size["width"]),
        U.VEHICLE_LENGTH.to_si(size["length"]),
        safety, special, supplemental,
        _copy(value["regional"]) if "regional" in value else None,
        tuple(repeats),
        tuple(order) if order and order != sorted(set(order)) else ())


# ======================================================================== SI model -> raw
def _accuracy_to_raw(acc: Any, path: str, scales: tuple[U.Scale, ...]) -> dict:
    """The raw PositionalAccuracy at ``path``; ``scales`` (major, minor, orientation) are the
    members' scales, whose paths the messages name."""
    if not isinstance(acc, PositionalAccuracy):
        raise J2735EncodeError(f"{path}: expected a PositionalAccuracy, got {shown(acc)}",
                               field=path, value=acc)
    major, minor, orient = scales
    return {"semiMajor": major.to_count(acc.semi_major_m),
            "semiMinor": minor.to_count(acc.semi_minor_m),
            "orientation": orient.to_count(acc.orientation_deg)}


def _point_to_raw(p: Any, tangent: U.LocalTangent | None) -> dict:
    """The raw PathHistoryPoint of a PathPoint; ``tangent`` maps metres to offsets at the
    frame's latitude (``None``: that latitude is unavailable). Errors name the un-indexed
    path (``crumbData.latOffset``)."""
    path = U.PATH_POINT
    if not isinstance(p, PathPoint):
        raise J2735EncodeError(f"{path}: expected a PathPoint, got {shown(p)}", field=path,
                               value=p)
    if p.offsets_raw is not None:
        pair = p.offsets_raw
        if (not isinstance(pair, tuple) or len(pair) != 2
                or not all(type(c) is int and -131072 <= c <= 131071 for c in pair)):
            raise J2735EncodeError(f"{path}: offsets_raw {shown(pair)} is not two counts in "
                                   f"[-131072, 131071]", field=path, value=pair)
        lat_c, lon_c = pair
    elif p.north_m is None and p.east_m is None:
        lat_c = lon_c = _OFFSET_UNAV
    elif tangent is None:
        raise J2735EncodeError(f"{path}: north_m/east_m need the message latitude to map "
                               f"to degrees, but coreData.lat is unavailable (give "
                               f"offsets_raw instead)", field=path, value=p)
    else:
        lat_c, lon_c = tangent.to_counts(p.north_m, p.east_m)
    out = {"latOffset": lat_c, "lonOffset": lon_c,
           "elevationOffset": U.ELEVATION_OFFSET.to_count(p.up_m),
           "timeOffset": U.TIME_OFFSET.to_count(p.age_s)}
    explicit = p.explicit_unavailable
    if explicit.__class__ is not tuple or explicit:  # not the usual (): check it
        if not isinstance(explicit, tuple) or any(k not in _EXPLICIT for k in explicit):
            raise J2735EncodeError(f"{path}: explicit_unavailable {shown(explicit)} is not a "
                                   f"tuple of {', '.join(_EXPLICIT)}", field=path,
                                   value=explicit)
    if p.speed_mps is not None or "speed" in explicit:
        out["speed"] = U.PATH_SPEED.to_count(p.speed_mps)
    if p.accuracy is not None:
        out["posAccuracy"] = _accuracy_to_raw(p.accuracy, _POINT_ACCURACY, _PATH_ACCURACY)
    if p.heading_deg is not None or "heading" in explicit:
        out["heading"] = U.COARSE_HEADING.to_count(p.heading_deg)
    return out


def _points_to_raw(points: tuple, frame_lat: float | None) -> list[dict]:
    """The raw crumbData of PathPoints, metres mapped at latitude ``frame_lat`` [deg]."""
    return _each_point(_point_to_raw, points, frame_lat)


def _flags_to_raw(names: Any, nbits: Any, bit_names: tuple[str, ...], root: int,
                  path: str) -> BitString:
    idx = _bit_indices(names, bit_names, path)
    return _bits_to_raw(idx, _default_nbits(idx, root) if nbits is None else nbits, path)


def _safety_to_raw(s: Any, frame_lat: float | None) -> dict:
    if not isinstance(s, VehicleSafety):
        raise J2735EncodeError(f"{_VSE}: expected a VehicleSafety, got {shown(s)}", field=_VSE,
                               value=s)
    out: dict[str, Any] = {}
    if s.events is not None:
        out["events"] = _flags_to_raw(s.events, s.events_nbits, EVENT_FLAG_BITS, _EVENTS_ROOT,
                                      _EVENTS_PATH)
    if s.path_history is not None:
        ph, ph_path = s.path_history, _HISTORY_PATH
        if not isinstance(ph, PathHistory):
            raise J2735EncodeError(f"{ph_path}: expected a PathHistory, got {shown(ph)}",
                                   field=ph_path, value=ph)
        points = ph.points
        if not isinstance(points, tuple) or not 1 <= len(points) <= 23:
            given = len(points) if isinstance(points, tuple) else shown(points)
            raise J2735EncodeError(f"{ph_path}.crumbData: points must be a tuple of 1 to 23 "
                                   f"PathPoints, got {given}",
                                   field=f"{ph_path}.crumbData", value=points)
        raw_ph: dict[str, Any] = {}
        if ph.initial_position is not None:
            raw_ph["initialPosition"] = _copy(ph.initial_position)
        if ph.gnss_status is not None:
            raw_ph["currGNSSstatus"] = _check_bitstring(ph.gnss_status, _GNSS_PATH, 8)
        raw_ph["crumbData"] = _points_to_raw(points, frame_lat)
        out["pathHistory"] = raw_ph
    if s.path_prediction is not None:
        pp = s.path_prediction
        if not isinstance(pp, PathPrediction):
            raise J2735EncodeError(f"{_PREDICTION_PATH}: expected a PathPrediction, got "
                                   f"{shown(pp)}", field=_PREDICTION_PATH, value=pp)
        out["pathPrediction"] = {"radiusOfCurve": U.RADIUS_OF_CURVE.to_count(pp.radius_m),
                                 "confidence": U.CONFIDENCE.to_count(pp.confidence_pct)}
    if s.lights is not None:
        out["lights"] = _flags_to_raw(s.lights, s.lights_nbits, EXTERIOR_LIGHT_BITS,
                                      _LIGHTS_ROOT, _LIGHTS_PATH)
    return out


def to_raw(bsm: BasicSafetyMessage) -> dict:
    """The raw ``MessageFrame`` tree of an SI message (inverse of :func:`from_raw`).

    Raises:
        J2735EncodeError: a value the field cannot carry; the message names the field, the
            value and the allowed range.
    """
    if not isinstance(bsm, BasicSafetyMessage):
        raise J2735EncodeError(f"expected a BasicSafetyMessage, got {type(bsm).__name__}",
                               value=bsm)
    lat_count = U.LATITUDE.to_count(bsm.lat_deg)
    frame_lat = U.LATITUDE.to_si(lat_count)  # on the grid, exactly as from_raw sees it
    accel, brakes = bsm.accel, bsm.brakes
    if not isinstance(accel, AccelerationSet):
        raise J2735EncodeError(f"coreData.accelSet: expected an AccelerationSet, got "
                               f"{shown(accel)}", field="coreData.accelSet", value=accel)
    if not isinstance(brakes, BrakeStatus):
        raise J2735EncodeError(f"coreData.brakes: expected a BrakeStatus, got {shown(brakes)}",
                               field="coreData.brakes", value=brakes)
    wheel = _lookup(_WHEEL_BRAKES_RAW, brakes.wheel_brakes)  # names in bit order, else None
    wheel_bits = None if wheel else _bit_indices(brakes.wheel_brakes, WHEEL_BRAKE_BITS,
                                                 _WHEELS)
    core = {
        "msgCnt": U.MSG_COUNT.to_count(bsm.msg_cnt),
        "id": _octets_to_raw(bsm.temporary_id, 4, "coreData.id"),
        "secMark": U.SEC_MARK.to_count(bsm.sec_mark_ms),
        "lat": lat_count,
        "long": U.LONGITUDE.to_count(bsm.lon_deg),
        "elev": U.ELEVATION.to_count(bsm.elevation_m),
        "accuracy": _accuracy_to_raw(bsm.accuracy, "coreData.accuracy", _CORE_ACCURACY),
        "transmission": _enum_to_raw(bsm.transmission, TRANSMISSION_STATES,
                                     "coreData.transmission"),
        "speed": U.SPEED.to_count(bsm.speed_mps),
        "heading": U.HEADING.to_count(bsm.heading_deg),
        "angle": U.STEERING_WHEEL_ANGLE.to_count(bsm.steering_wheel_angle_deg),
        "accelSet": {"long": U.ACCEL_LONG.to_count(accel.lon_mps2),
                     "lat": U.ACCEL_LAT.to_count(accel.lat_mps2),
                     "vert": U.ACCEL_VERT.to_count(accel.vert_mps2),
                     "yaw": U.YAW_RATE.to_count(accel.yaw_rate_dps)},
        "brakes": {
            "wheelBrakes": wheel or _bits_to_raw(wheel_bits, 5, _WHEELS),
            "traction": _enum_to_raw(brakes.traction, TRACTION_CONTROL_STATES,
                                     "coreData.brakes.traction"),
            "abs": _enum_to_raw(brakes.abs, ANTI_LOCK_BRAKE_STATES, "coreData.brakes.abs"),
            "scs": _enum_to_raw(brakes.scs, STABILITY_CONTROL_STATES, "coreData.brakes.scs"),
            "brakeBoost": _enum_to_raw(brakes.brake_boost, BRAKE_BOOST_STATES,
                                       "coreData.brakes.brakeBoost"),
            "auxBrakes": _enum_to_raw(brakes.aux_brakes, AUXILIARY_BRAKE_STATES,
                                      "coreData.brakes.auxBrakes")},
        "size": {"width": U.VEHICLE_WIDTH.to_count(bsm.width_m),
                 "length": U.VEHICLE_LENGTH.to_count(bsm.length_m)},
    }
    value: dict[str, Any] = {"coreData": core}
    parts: dict[int, Any] = {}
    if bsm.safety is not None:
        parts[0] = _safety_to_raw(bsm.safety, frame_lat)
    for pid, raw, name in ((1, bsm.special, "special"), (2, bsm.supplemental, "supplemental")):
        if raw is not None:
            if not isinstance(raw, dict):
                raise J2735EncodeError(f"{name}: expected the raw {PART_II_TYPES[pid]} "
                                       f"mapping, got {shown(raw)}", field=name, value=raw)
            parts[pid] = _copy(raw)
    repeats = bsm.part_ii_repeats
    if repeats.__class__ is not tuple or repeats:  # not the usual (): check it
        if not isinstance(repeats, tuple) or not all(
                isinstance(e, dict) and set(e) == {"partII-Id", "partII-Value"}
                and e["partII-Id"] in PART_II_TYPES and isinstance(e["partII-Value"], dict)
                for e in repeats):
            raise J2735EncodeError(f"part_ii_repeats: {shown(repeats)} is not a tuple of raw "
                                   f"{{'partII-Id', 'partII-Value'}} entries",
                                   field="part_ii_repeats", value=repeats)
    order = bsm.part_ii_order
    if order.__class__ is not tuple or order:  # not the usual (): check it
        if not isinstance(order, tuple) or any(pid not in PART_II_TYPES for pid in order):
            raise J2735EncodeError(f"part_ii_order: {shown(order)} is not a tuple of ids from "
                                   f"{sorted(PART_II_TYPES)}", field="part_ii_order",
                                   value=order)
    entries = [{"partII-Id": pid, "partII-Value": parts[pid]} for pid in sorted(parts)]
    entries += [_copy(e) for e in repeats]
    if order:  # the frame's order: for each id in turn, the next entry not yet sent
        rest, entries = entries, []
        for pid in order:
            for k, entry in enumerate(rest):
                if entry["partII-Id"] == pid:
                    entries.append(rest.pop(k))
                    break
        entries += rest
    if entries:
        value["partII"] = entries
    if bsm.regional is not None:
        if not isinstance(bsm.regional, list):
            raise J2735EncodeError(f"regional: expected a list, got {shown(bsm.regional)}",
                                   field="regional", value=bsm.regional)
        value["regional"] = _copy(bsm.regional)
    return {"messageId": BSM_MESSAGE_ID, "value": value}


# ==================================================================================== JSON
# Raw parts go through jsonio's schema-driven conversion, inside a MessageFrame skeleton.
_RAW_PARTS = {
    "special": (lambda x: {"partII": [{"partII-Id": 1, "partII-Value": x}]},
                lambda v: v["partII"][0]["partII-Value"], "value.partII[0].partII-Value"),
    "supplemental": (lambda x: {"partII": [{"partII-Id": 2, "partII-Value": x}]},
                     lambda v: v["partII"][0]["partII-Value"], "value.partII[0].partII-Value"),
    "regional": (lambda x: {"regional": x}, lambda v: v["regional"], "value.regional"),
    "partII": (lambda x: {"partII": x}, lambda v: tuple(v["partII"]), "value.partII"),
    "ipos": (lambda x: {"partII": [{"partII-Id": 0, "partII-Value": {
        "pathHistory": {"initialPosition": x}}}]},
        lambda v: v["partII"][0]["partII-Value"]["pathHistory"]["initialPosition"],
        "value.partII[0].partII-Value.pathHistory.initialPosition"),
}


def _raw_from_json(kind: str, value: Any, key: str) -> Any:
    wrap, unwrap, prefix = _RAW_PARTS[kind]
    try:
        tree = raw_from_jsonable({"messageId": BSM_MESSAGE_ID, "value": wrap(value)})
    except J2735EncodeError as exc:
        where = exc.field or prefix
        where = key + where[len(prefix):] if where.startswith(prefix) else key
        message = str(exc).replace(prefix, key, 1)
        raise J2735EncodeError(message, field=where, value=exc.value) from None
    return unwrap(tree["value"])


def _json_fail(key: str, what: str, value: Any) -> J2735EncodeError:
    return J2735EncodeError(f"{key}: {what}, got {shown(value)}", field=key, value=value)


def _split_optional(tp: Any) -> tuple[Any, bool]:
    if typing.get_origin(tp) in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0], len(args) < len(typing.get_args(tp))
    return tp, False


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


#: Fields that only make rare frames re-encode unchanged; the JSON form leaves them out
#: while they hold their defaults (reading JSON restores the defaults).
_BOOKKEEPING = frozenset({"events_nbits", "lights_nbits", "offsets_raw",
                          "explicit_unavailable", "part_ii_repeats", "part_ii_order"})

#: Fields that stand for a J2735 OPTIONAL member (Part II and regional entries included):
#: reading JSON, leaving one out means absent, as null does. Every other field of an
#: object must be given, null where it is unavailable (the dataclass defaults are for
#: Python callers; a JSON object with a key missing is a mistake, not "unavailable").
_OPTIONAL: dict[type, frozenset[str]] = {
    BasicSafetyMessage: frozenset({"safety", "special", "supplemental", "regional"}),
    VehicleSafety: frozenset({"events", "path_history", "path_prediction", "lights"}),
    PathHistory: frozenset({"initial_position", "gnss_status"}),
    PathPoint: frozenset({"speed_mps", "accuracy", "heading_deg"}),
}


def _encode(value: Any, tp: Any, key: str, raw: str | None = None) -> Any:
    tp, optional = _split_optional(tp)
    if value is None:
        if optional:
            return None
        raise _json_fail(key, "must not be None", value)
    if raw is not None:
        if raw == "partII" and isinstance(value, tuple):
            value = list(value)  # a tuple of entries, not a BIT STRING
        if not isinstance(value, (dict, list)):
            raise _json_fail(key, "expected a raw tree (dict or list)", value)
        return raw_to_jsonable(value)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, tp):
            raise _json_fail(key, f"expected a {tp.__name__}", value)
        hints = _hints(tp)
        return {f.name: _encode(getattr(value, f.name), hints[f.name], f"{key}.{f.name}"
                                .lstrip("."), f.metadata.get("raw"))
                for f in dataclasses.fields(tp)
                if not (f.name in _BOOKKEEPING and getattr(value, f.name) == f.default)}
    if tp == BitString:
        if (not isinstance(value, tuple) or len(value) != 2 or not isinstance(value[0], bytes)
                or type(value[1]) is not int):
            raise _json_fail(key, "expected (bytes, number_of_bits)", value)
        return [value[0].hex(), value[1]]
    if typing.get_origin(tp) is tuple:
        if not isinstance(value, tuple):
            raise _json_fail(key, "expected a tuple", value)
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return [_encode(v, args[0], f"{key}[{i}]") for i, v in enumerate(value)]
        if len(value) != len(args):
            raise _json_fail(key, f"expected {len(args)} items", value)
        return [_encode(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args))]
    if tp is bytes:
        if not isinstance(value, (bytes, bytearray)):
            raise _json_fail(key, "expected bytes", value)
        return bytes(value).hex()
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _json_fail(key, "expected a number", value)
        return float(value)
    if tp is int:
        if type(value) is not int:
            raise _json_fail(key, "expected an int", value)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise _json_fail(key, "expected a str", value)
        return value
    raise _json_fail(key, f"cannot convert type {tp!r}", value)  # pragma: no cover


def _decode(value: Any, tp: Any, key: str, raw: str | None = None) -> Any:
    tp, optional = _split_optional(tp)
    if value is None:
        if optional:
            return None
        raise _json_fail(key, "must not be null", value)
    if raw is not None:
        return _raw_from_json(raw, value, key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise _json_fail(key, f"expected an object ({tp.__name__})", value)
        hints, fields = _hints(tp), {f.name: f for f in dataclasses.fields(tp)}
        for name in value:
            if name not in fields:
                sub = f"{key}.{name}".lstrip(".")
                raise J2735EncodeError(f"{sub}: unknown key; {tp.__name__} has "
                                       f"{', '.join(fields)}", field=sub, value=value[name])
        kwargs = {}
        for name, f in fields.items():
            sub = f"{key}.{name}".lstrip(".")
            if name in value:
                kwargs[name] = _decode(value[name], hints[name], sub, f.metadata.get("raw"))
            elif name not in _BOOKKEEPING and name not in _OPTIONAL.get(tp, ()):
                nullable = _split_optional(hints[name])[1]
                raise J2735EncodeError(f"{sub}: missing" + (" (null if unavailable)"
                                                            if nullable else ""), field=sub)
        return tp(**kwargs)
    if tp == BitString:
        if (not isinstance(value, list) or len(value) != 2 or not isinstance(value[0], str)
                or type(value[1]) is not int):
            raise _json_fail(key, "expected [hex, number_of_bits]", value)
        return (_decode(value[0], bytes, key), value[1])
    if typing.get_origin(tp) is tuple:
        if not isinstance(value, list):
            raise _json_fail(key, "expected a list", value)
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _json_fail(key, f"expected a list of {len(args)} items", value)
        return tuple(_decode(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is bytes:
        if not isinstance(value, str):
            raise _json_fail(key, "expected a hex string", value)
        try:
            return bytes.fromhex(value)
        except ValueError:
            raise _json_fail(key, "expected a hex string", value) from None
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _json_fail(key, "expected a number", value)
        return float(value)
    if tp is int:
        if type(value) is not int:
            raise _json_fail(key, "expected an integer", value)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise _json_fail(key, "expected a string", value)
        return value
    raise _json_fail(key, f"cannot convert type {tp!r}", value)  # pragma: no cover


def to_jsonable(bsm: BasicSafetyMessage) -> dict:
    """A JSON-ready dict of ``bsm``: field names as keys, bytes as hex, tuples as lists,
    bit strings as ``[hex, number_of_bits]``, raw parts as in :func:`j2735.raw_to_jsonable`.

    Raises:
        J2735EncodeError: a field holds a value of the wrong type (the message names it).
    """
    return _encode(bsm, BasicSafetyMessage, "")


def from_jsonable(d: dict) -> BasicSafetyMessage:
    """The message a :func:`to_jsonable` dict describes (its exact inverse).

    Every object must give all its keys (null for unavailable), except those of J2735
    OPTIONAL members, whose absence means absent, and the bookkeeping keys
    :func:`to_jsonable` leaves out at their defaults.

    Raises:
        J2735EncodeError: an unknown or missing key, or a value of the wrong type; the
            message names the key (``safety.path_history.points[2].north_m: missing``).
    """
    return _decode(d, BasicSafetyMessage, "")
