"""Exact conversion between SI values and J2735 integer counts, one table row per field.

Every numeric BSM field is described by a :class:`Scale`: its dotted ASN.1 path, the size of
one count (LSB) in SI units, the valid count range, the count meaning "unavailable" (if any),
whether the end counts saturate ("this value or beyond") and whether the field is an angle
taken modulo 360 deg. :meth:`Scale.to_si` and :meth:`Scale.to_count` convert both ways:

- ``to_count`` rounds to the nearest count, halves away from zero, judged on the decimal value
  the float stands for (``repr``), so 0.05 m/s is 2.5 counts of 0.02 m/s and becomes 3
  (angles: away from zero once taken into [0, 360), so -180 deg and 180 deg agree);
- ``to_si`` returns the double nearest to the exact count times LSB, so ``to_count(to_si(n)) == n``
  for every valid count, sentinels included;
- ``None`` stands for the "unavailable" count; a field without one refuses ``None``;
- out-of-range, non-finite and non-numeric values raise :class:`J2735EncodeError` whose message
  names the field, the value and the allowed range. Values are checked after rounding, so one
  that rounds onto the last valid count is accepted.

SI units used: speed [m/s], acceleration [m/s^2] (vertical too: J2735 counts 0.02 g, converted
with standard gravity g = 9.80665 m/s^2), yaw rate [deg/s], angles [deg], elevation, lengths and
offsets [m], secMark [ms] (an int), times [s], confidence [%].
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass, field, replace
from decimal import Decimal
from fractions import Fraction
from typing import NoReturn

from .errors import J2735DecodeError, J2735EncodeError, shown

__all__ = [
    "Scale",
    "STANDARD_GRAVITY",
    "WGS84_A",
    "WGS84_F",
    "WGS84_E2",
    "meridional_radius",
    "prime_vertical_radius",
    "local_tangent_lsbs",
    "local_tangent_scales",
    "LocalTangent",
    "MSG_COUNT",
    "SEC_MARK",
    "LATITUDE",
    "LONGITUDE",
    "ELEVATION",
    "SEMI_MAJOR",
    "SEMI_MINOR",
    "ORIENTATION",
    "SPEED",
    "HEADING",
    "STEERING_WHEEL_ANGLE",
    "ACCEL_LONG",
    "ACCEL_LAT",
    "ACCEL_VERT",
    "YAW_RATE",
    "VEHICLE_WIDTH",
    "VEHICLE_LENGTH",
    "PATH_POINT",
    "LAT_OFFSET",
    "LON_OFFSET",
    "ELEVATION_OFFSET",
    "TIME_OFFSET",
    "PATH_SPEED",
    "PATH_SEMI_MAJOR",
    "PATH_SEMI_MINOR",
    "PATH_ORIENTATION",
    "COARSE_HEADING",
    "RADIUS_OF_CURVE",
    "CONFIDENCE",
    "PART_I",
    "PART_II",
    "SCALES",
]

STANDARD_GRAVITY = Fraction("9.80665")
"""Standard gravity g [m/s^2], used to express VerticalAcceleration (0.02 g counts) in m/s^2."""

WGS84_A = 6378137.0
"""WGS-84 semi-major axis [m]."""
WGS84_F = 1 / 298.257223563
"""WGS-84 flattening [-]."""
WGS84_E2 = WGS84_F * (2 - WGS84_F)
"""WGS-84 first eccentricity squared [-]."""


def _fmt(v: Fraction | float | int) -> str:
    """A bound for messages: integers without ``.0``, others with up to 10 significant digits."""
    f = float(v)
    if f.is_integer():
        return str(int(f))
    return f"{f:.10g}"


@dataclass(frozen=True, slots=True)
class Scale:
    """How one kind of J2735 INTEGER field maps to an SI value.

    The SI value of count ``n`` is ``offset + n * lsb``.

    Attributes:
        path: dotted ASN.1 path of the field (``"coreData.speed"``), used in error messages.
        asn_type: the J2735 type name (``"Speed"``).
        unit: SI unit of the values (``"m/s"``; ``""`` for plain counts).
        lsb: SI units per count, exact.
        lo, hi: the ASN.1 range of counts, sentinels included.
        unavailable: the count meaning "unavailable" (``None`` <-> this count), or ``None`` when
            the field has no such count.
        sat_lo, sat_hi: the lowest / highest value count also stands for everything beyond it,
            so values past it saturate instead of raising.
        wrap: the value is an angle [deg] taken modulo 360 (360/lsb must be a whole number of
            counts, and that count is never produced: 359.999 deg becomes 0).
        offset: SI value of count 0, exact.
        integer: ``to_si`` returns an ``int`` (e.g. secMark [ms]).
        aliases: ``(count, same_as)`` pairs for counts outside the range that mean a valid one;
            Longitude rounds -180 deg to -1800000000, which is carried as +1800000000.
        vlo, vhi: (derived) the range of counts that carry a value, i.e. without
            "unavailable".
    """

    path: str
    asn_type: str
    unit: str
    lsb: Fraction
    lo: int
    hi: int
    unavailable: int | None = None
    sat_lo: bool = False
    sat_hi: bool = False
    wrap: bool = False
    offset: Fraction = Fraction(0)
    integer: bool = False
    aliases: tuple[tuple[int, int], ...] = ()
    # derived in __post_init__
    vlo: int = field(init=False, repr=False, compare=False)
    vhi: int = field(init=False, repr=False, compare=False)
    _period: int | None = field(init=False, repr=False, compare=False)
    _lsb_f: float = field(init=False, repr=False, compare=False)
    _off_f: float = field(init=False, repr=False, compare=False)
    _num: int = field(init=False, repr=False, compare=False)
    _add: int = field(init=False, repr=False, compare=False)
    _den: int = field(init=False, repr=False, compare=False)
    _range_text: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lsb, off = Fraction(self.lsb), Fraction(self.offset)
        if lsb <= 0 or self.lo > self.hi:
            raise ValueError(f"{self.path}: bad scale (lsb {lsb}, range {self.lo}..{self.hi})")
        unav = self.unavailable
        if unav is not None and unav not in (self.lo, self.hi):
            raise ValueError(f"{self.path}: unavailable count must be an end of the range")
        vlo = self.lo + (unav == self.lo)
        vhi = self.hi - (unav == self.hi)
        period = None
        if self.wrap:
            p = Fraction(360) / lsb
            if p.denominator != 1 or self.lo != 0 or p > vhi + 1 or vlo != 0:
                raise ValueError(f"{self.path}: 360 deg is not a whole number of counts in range")
            period = int(p)
        if self.integer and (lsb.denominator != 1 or off.denominator != 1):
            raise ValueError(f"{self.path}: integer scale needs whole lsb and offset")
        s = object.__setattr__
        s(self, "lsb", lsb)
        s(self, "offset", off)
        s(self, "vlo", vlo)
        s(self, "vhi", vhi)
        s(self, "_period", period)
        s(self, "_lsb_f", float(lsb))
        s(self, "_off_f", float(off))
        # value = (add + n * num) / den, evaluated as an exact int ratio (correctly rounded)
        s(self, "_num", lsb.numerator * off.denominator)
        s(self, "_add", off.numerator * lsb.denominator)
        s(self, "_den", lsb.denominator * off.denominator)
        unit = f" {self.unit}" if self.unit else ""
        if period is not None:
            text = f"any finite angle (taken modulo 360){unit}"
        else:
            ends = [vlo, vhi, *(a for a, _ in self.aliases)]
            lo_t = "(-inf" if self.sat_lo else "[" + _fmt(off + min(ends) * lsb)
            hi_t = "inf)" if self.sat_hi else _fmt(off + max(ends) * lsb) + "]"
            text = f"{lo_t}, {hi_t}{unit}"
            sat = [_fmt(off + n * lsb) for n, on in ((vlo, self.sat_lo), (vhi, self.sat_hi))
                   if on]
            if sat:
                text += f" (saturating at {' and '.join(sat)})"
        s(self, "_range_text", text)

    # ----------------------------------------------------------------------------- properties
    @property
    def min_si(self) -> float:
        """SI value of the lowest value count (excluding "unavailable") [unit]."""
        return self._value(self.vlo)

    @property
    def max_si(self) -> float:
        """SI value of the highest value count (excluding "unavailable") [unit]."""
        return self._value(self.vhi)

    @property
    def range_text(self) -> str:
        """The accepted SI values in words, as error messages give them."""
        return self._range_text

    # ----------------------------------------------------------------------------- conversion
    def _value(self, n: int) -> float | int:
        """SI value [unit] of a count known to be in range: the double nearest the exact
        ``offset + n * lsb`` (an exact int ratio, which Python divides correctly rounded)."""
        if self.integer:
            return (self._add + n * self._num) // self._den
        return (self._add + n * self._num) / self._den

    def to_si(self, n: int, field: str | None = None) -> float | int | None:
        """SI value [unit] of count ``n``; ``None`` for the unavailable count.

        Raises :class:`J2735DecodeError` naming the field when ``n`` is not an integer in the
        ASN.1 range. ``field`` overrides the path in messages (e.g. with a list index).
        """
        if n.__class__ is int:  # the fast path: a plain int, the codec's own output
            if self.vlo <= n <= self.vhi:
                if self.integer:
                    return (self._add + n * self._num) // self._den
                return (self._add + n * self._num) / self._den
            if n == self.unavailable:
                return None
        return self._to_si_checked(n, field)

    def _to_si_checked(self, n: object, field: str | None) -> float | int | None:
        """:meth:`to_si` for any input: int-like types, or the error naming the field."""
        if n.__class__ is not int:
            if isinstance(n, bool) or not isinstance(n, numbers.Integral):
                path = field or self.path
                raise J2735DecodeError(
                    f"{path}: {shown(n)} is a {type(n).__name__}, not an integer count in "
                    f"[{self.lo}, {self.hi}]",
                    field=path,
                )
            n = int(n)
        if n == self.unavailable:
            return None
        if n < self.lo or n > self.hi:
            path = field or self.path
            raise J2735DecodeError(
                f"{path}: count {n} is outside [{self.lo}, {self.hi}]", field=path
            )
        return self._value(n)

    def to_count(self, x: float | int | None, field: str | None = None) -> int:
        """Count for SI value ``x`` [unit], rounded to the nearest LSB (halves away from zero).

        ``None`` gives the unavailable count. Values beyond a saturating end give that end,
        angles wrap modulo 360 deg. Raises :class:`J2735EncodeError` naming the field, the value
        and the allowed range otherwise. ``field`` overrides the path in messages.
        """
        cls = x.__class__
        if cls is float:  # the fast path: a plain float clear of a tie (_nearest, inline)
            q = (x - self._off_f) / self._lsb_f
            if -_Q_MAX < q < _Q_MAX:  # also false for nan
                n = round(q)
                if -_NOT_TIE < q - n < _NOT_TIE:
                    if self._period is None and self.vlo <= n <= self.vhi:
                        return n
                    return self._fit(n, x, field)
        elif cls is int:
            return self._fit(_round_ratio(x * self._den - self._add, self._num, self.wrap),
                             x, field)
        elif x is None:
            if self.unavailable is None:
                self._fail(x, field, "is not allowed: the field has no unavailable value;"
                           " expected a number in")
            return self.unavailable  # type: ignore[return-value]
        return self._to_count_checked(x, field)

    def _to_count_checked(self, x: object, field: str | None) -> int:
        """:meth:`to_count` for any other input: ties, float and int subclasses, other
        numbers, or the error naming the field."""
        if isinstance(x, float):
            n = self._round_float(x, field)
        elif isinstance(x, bool) or not isinstance(x, numbers.Real):
            self._fail(x, field, f"is a {type(x).__name__}, not a number; expected a number in")
        elif isinstance(x, numbers.Integral):
            n = _round_ratio(int(x) * self._den - self._add, self._num, self.wrap)
        else:
            n = self._round_float(float(x), field)
        return self._fit(n, x, field)

    def _fit(self, n: int, x: object, field: str | None) -> int:
        """Count ``n`` (rounded from ``x``) taken modulo 360 deg, into the range, onto an
        alias or onto a saturating end; the error naming the field otherwise."""
        period = self._period
        if period is not None:
            return n % period
        if self.vlo <= n <= self.vhi:
            return n
        for alias, same in self.aliases:
            if n == alias:
                return same
        if n < self.vlo and self.sat_lo:
            return self.vlo
        if n > self.vhi and self.sat_hi:
            return self.vhi
        self._fail(x, field, "is outside")

    def _round_float(self, x: float, field: str | None) -> int:
        """Nearest count to float ``x``, halves away from zero (angles: up); ties within
        1e-9 LSB are decided exactly on the decimal value the float stands for."""
        if not math.isfinite(x):
            self._fail(x, field, "is not a finite number; expected a number in")
        q = (x - self._off_f) / self._lsb_f
        a = abs(q)
        if a == math.inf:  # x / lsb overflows a float: work exactly
            p, d = float(x).as_integer_ratio()
            return _round_ratio(p * self._den - self._add * d, d * self._num, self.wrap)
        n = math.floor(a)
        frac = a - n
        if abs(frac - 0.5) <= 1e-9 + 1e-12 * a:
            # Near a tie: decide exactly on the decimal value the float stands for.
            p, d = Decimal(repr(float(x))).as_integer_ratio()
            return _round_ratio(p * self._den - self._add * d, d * self._num, self.wrap)
        if frac > 0.5:
            n += 1
        return -n if q < 0 else n

    def _fail(self, x: object, field: str | None, what: str) -> NoReturn:
        path = field or self.path
        number = isinstance(x, numbers.Real) and not isinstance(x, bool)
        unit = f" {self.unit}" if self.unit and number else ""
        raise J2735EncodeError(f"{path}: {shown(x)}{unit} {what} {self._range_text}",
                               field=path, value=x)


_Q_MAX = 2.0 ** 31
_NOT_TIE = 0.49999


def _nearest(q: float) -> int | None:
    """Nearest integer to the quotient ``q = x / lsb``, or ``None`` when the float ``q`` cannot
    decide it: beyond +/-2**31 (or not finite), or within 1e-5 of a half.

    For ``|q| < 2**31`` the float quotient is within 7e-7 of the exact ratio of the decimal
    value ``x`` stands for (``lsb`` and the division each add 1.1e-16 relative, ``repr`` at
    most as much), so outside that margin ``round(q)`` is the nearest count, the same that
    exact arithmetic gives; ties, and everything within the margin, are left to it.
    """
    if -_Q_MAX < q < _Q_MAX:  # also false for nan
        n = round(q)
        if -_NOT_TIE < q - n < _NOT_TIE:
            return n
    return None


def _round_ratio(p: int, q: int, half_up: bool = False) -> int:
    """Nearest integer to the exact ratio ``p / q`` (``q > 0``), halves away from zero.

    With ``half_up`` halves go up instead: for angles, that is away from zero on the angle
    taken into [0, 360), so -180 deg and +180 deg give the same count.
    """
    if half_up:
        return (2 * p + q) // (2 * q)
    n = (2 * abs(p) + q) // (2 * q)
    return -n if p < 0 else n


# ------------------------------------------------------------------------------ geodesy
def meridional_radius(lat_deg: float) -> float:
    """WGS-84 meridional radius of curvature M at latitude ``lat_deg`` [deg], in [m]."""
    s = math.sin(math.radians(lat_deg))
    return WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s * s) ** 1.5


def prime_vertical_radius(lat_deg: float) -> float:
    """WGS-84 prime-vertical radius of curvature N at latitude ``lat_deg`` [deg], in [m]."""
    s = math.sin(math.radians(lat_deg))
    return WGS84_A / math.sqrt(1 - WGS84_E2 * s * s)


# ------------------------------------------------------------------------------ the table
F = Fraction
_DEG7 = F(1, 10**7)  # 1/10 micro degree


def _s(path: str, asn_type: str, unit: str, lsb: Fraction | int, lo: int, hi: int,
       unavailable: int | None = None, **kw: object) -> Scale:
    return Scale(path, asn_type, unit, F(lsb), lo, hi, unavailable, **kw)  # type: ignore[arg-type]


MSG_COUNT = _s("coreData.msgCnt", "MsgCount", "", 1, 0, 127, integer=True)
"""MsgCount: a plain count 0..127, no unavailable value."""
SEC_MARK = _s("coreData.secMark", "DSecond", "ms", 1, 0, 65535, 65535, integer=True)
"""DSecond: milliseconds within the minute [ms], an int; 60000..65534 (leap second, reserved)
pass through; 65535 unavailable."""
LATITUDE = _s("coreData.lat", "Latitude", "deg", _DEG7, -900000000, 900000001, 900000001)
"""Latitude [deg], 1e-7 deg counts; 900000001 unavailable."""
LONGITUDE = _s("coreData.long", "Longitude", "deg", _DEG7, -1799999999, 1800000001, 1800000001,
               aliases=((-1800000000, 1800000000),))
"""Longitude [deg], 1e-7 deg counts; -180 deg is carried as +180 (1800000000); 1800000001
unavailable."""
ELEVATION = _s("coreData.elev", "Elevation", "m", F(1, 10), -4096, 61439, -4096,
               sat_lo=True, sat_hi=True)
"""Elevation [m], 0.1 m counts; -4096 unavailable; -4095 is -409.5 m or below, 61439 is
6143.9 m or above."""
SEMI_MAJOR = _s("coreData.accuracy.semiMajor", "SemiMajorAxisAccuracy", "m", F(1, 20), 0, 255,
                255, sat_hi=True)
"""SemiMajorAxisAccuracy [m], 0.05 m counts; 254 is 12.7 m or more; 255 unavailable."""
SEMI_MINOR = _s("coreData.accuracy.semiMinor", "SemiMinorAxisAccuracy", "m", F(1, 20), 0, 255,
                255, sat_hi=True)
"""SemiMinorAxisAccuracy [m], 0.05 m counts; 254 is 12.7 m or more; 255 unavailable."""
ORIENTATION = _s("coreData.accuracy.orientation", "SemiMajorAxisOrientation", "deg",
                 F(360, 65535), 0, 65535, 65535, wrap=True)
"""SemiMajorAxisOrientation [deg] from true north, 360/65535 deg counts, modulo 360; 65535
unavailable."""
SPEED = _s("coreData.speed", "Speed", "m/s", F(1, 50), 0, 8191, 8191, sat_hi=True)
"""Speed [m/s], 0.02 m/s counts; 8190 is 163.8 m/s or more; 8191 unavailable."""
HEADING = _s("coreData.heading", "Heading", "deg", F(1, 80), 0, 28800, 28800, wrap=True)
"""Heading [deg] clockwise from north, 0.0125 deg counts, modulo 360; 28800 unavailable."""
STEERING_WHEEL_ANGLE = _s("coreData.angle", "SteeringWheelAngle", "deg", F(3, 2), -126, 127, 127,
                          sat_lo=True, sat_hi=True)
"""SteeringWheelAngle [deg], positive to the right, 1.5 deg counts; +/-126 is +/-189 deg or
beyond; 127 unavailable."""
ACCEL_LONG = _s("coreData.accelSet.long", "Acceleration", "m/s^2", F(1, 100), -2000, 2001, 2001,
                sat_lo=True, sat_hi=True)
"""Longitudinal Acceleration [m/s^2], 0.01 m/s^2 counts; +/-2000 is +/-20 m/s^2 or beyond;
2001 unavailable."""
ACCEL_LAT = _s("coreData.accelSet.lat", "Acceleration", "m/s^2", F(1, 100), -2000, 2001, 2001,
               sat_lo=True, sat_hi=True)
"""Lateral Acceleration [m/s^2], as :data:`ACCEL_LONG`."""
ACCEL_VERT = _s("coreData.accelSet.vert", "VerticalAcceleration", "m/s^2",
                F(2, 100) * STANDARD_GRAVITY, -127, 127, -127, sat_lo=True, sat_hi=True)
"""VerticalAcceleration [m/s^2]: J2735 counts 0.02 g, here 0.02 * 9.80665 = 0.196133 m/s^2;
-126 is -2.52 g or less, 127 is 2.54 g or more; -127 unavailable."""
YAW_RATE = _s("coreData.accelSet.yaw", "YawRate", "deg/s", F(1, 100), -32767, 32767)
"""YawRate [deg/s], 0.01 deg/s counts; no unavailable value, no saturation."""
VEHICLE_WIDTH = _s("coreData.size.width", "VehicleWidth", "m", F(1, 100), 0, 1023)
"""VehicleWidth [m], 0.01 m counts; J2735 defines no unavailable value (0 stays 0.0 m)."""
VEHICLE_LENGTH = _s("coreData.size.length", "VehicleLength", "m", F(1, 100), 0, 4095)
"""VehicleLength [m], 0.01 m counts; J2735 defines no unavailable value (0 stays 0.0 m)."""

PATH_POINT = "partII.VehicleSafetyExtensions.pathHistory.crumbData"
"""Path of a PathHistoryPoint; messages insert the index (``crumbData[3].latOffset``)."""
_PP = "partII.VehicleSafetyExtensions.pathPrediction"

LAT_OFFSET = _s(f"{PATH_POINT}.latOffset", "OffsetLL-B18", "deg", _DEG7, -131072, 131071, -131072,
                sat_lo=True, sat_hi=True)
"""OffsetLL-B18 latitude offset [deg], 1e-7 deg counts; +/-131071 is +/-0.0131071 deg or
beyond; -131072 unavailable. See :func:`local_tangent_scales` for metres."""
LON_OFFSET = _s(f"{PATH_POINT}.lonOffset", "OffsetLL-B18", "deg", _DEG7, -131072, 131071, -131072,
                sat_lo=True, sat_hi=True)
"""OffsetLL-B18 longitude offset [deg], as :data:`LAT_OFFSET`."""
ELEVATION_OFFSET = _s(f"{PATH_POINT}.elevationOffset", "VertOffset-B12", "m", F(1, 10), -2048,
                      2047, -2048, sat_lo=True, sat_hi=True)
"""VertOffset-B12 [m], 0.1 m counts; +/-2047 is +/-204.7 m or beyond; -2048 unavailable."""
TIME_OFFSET = _s(f"{PATH_POINT}.timeOffset", "TimeOffset", "s", F(1, 100), 1, 65535, 65535,
                 sat_hi=True)
"""TimeOffset [s] back from the message time, 0.01 s counts from 0.01 s; 65534 is 655.34 s or
more; 65535 unavailable."""
PATH_SPEED = replace(SPEED, path=f"{PATH_POINT}.speed")
"""Speed of a path point [m/s], as :data:`SPEED`."""
PATH_SEMI_MAJOR = replace(SEMI_MAJOR, path=f"{PATH_POINT}.posAccuracy.semiMajor")
"""Path point SemiMajorAxisAccuracy [m], as :data:`SEMI_MAJOR`."""
PATH_SEMI_MINOR = replace(SEMI_MINOR, path=f"{PATH_POINT}.posAccuracy.semiMinor")
"""Path point SemiMinorAxisAccuracy [m], as :data:`SEMI_MINOR`."""
PATH_ORIENTATION = replace(ORIENTATION, path=f"{PATH_POINT}.posAccuracy.orientation")
"""Path point SemiMajorAxisOrientation [deg], as :data:`ORIENTATION`."""
COARSE_HEADING = _s(f"{PATH_POINT}.heading", "CoarseHeading", "deg", F(3, 2), 0, 240, 240,
                    wrap=True)
"""CoarseHeading [deg], 1.5 deg counts, modulo 360; 240 unavailable."""
RADIUS_OF_CURVE = _s(f"{_PP}.radiusOfCurve", "RadiusOfCurvature", "m", F(1, 10), -32767, 32767,
                     32767, sat_lo=True, sat_hi=True)
"""RadiusOfCurvature [m], positive curving to the right, 0.1 m counts; 32767 (here ``None``)
means a straight path; J2735 caps radii at the largest value, so beyond -3276.7 m and
+3276.6 m saturate."""
CONFIDENCE = _s(f"{_PP}.confidence", "Confidence", "%", F(1, 2), 0, 200)
"""Confidence [%], 0.5 % counts; no unavailable value."""

PART_I: tuple[Scale, ...] = (
    MSG_COUNT, SEC_MARK, LATITUDE, LONGITUDE, ELEVATION, SEMI_MAJOR, SEMI_MINOR, ORIENTATION,
    SPEED, HEADING, STEERING_WHEEL_ANGLE, ACCEL_LONG, ACCEL_LAT, ACCEL_VERT, YAW_RATE,
    VEHICLE_WIDTH, VEHICLE_LENGTH,
)
"""Scales of every numeric BSMcoreData field."""
PART_II: tuple[Scale, ...] = (
    LAT_OFFSET, LON_OFFSET, ELEVATION_OFFSET, TIME_OFFSET, PATH_SPEED, PATH_SEMI_MAJOR,
    PATH_SEMI_MINOR, PATH_ORIENTATION, COARSE_HEADING, RADIUS_OF_CURVE, CONFIDENCE,
)
"""Scales of the numeric VehicleSafetyExtensions fields that the SI model converts."""
SCALES: dict[str, Scale] = {s.path: s for s in PART_I + PART_II}
"""Every scale by its dotted path."""


_K_OFFSET = math.pi / 180 * 1e-7
"""Radians in one OffsetLL-B18 count (1e-7 deg)."""
_A_1_E2 = WGS84_A * (1 - WGS84_E2)


def local_tangent_lsbs(lat_deg: float) -> tuple[float, float]:
    """Metres north and metres east [m] of one OffsetLL-B18 count (1e-7 deg) at ``lat_deg``.

    A linear local-tangent mapping: ``M * pi/180 * 1e-7`` m north and
    ``N * cos(lat) * pi/180 * 1e-7`` m east, with the WGS-84 meridional (M, as
    :func:`meridional_radius`) and prime-vertical (N, as :func:`prime_vertical_radius`) radii of
    curvature at latitude ``lat_deg`` [deg]. Near the poles the east LSB shrinks towards zero.
    """
    phi = math.radians(lat_deg)
    s = math.sin(phi)
    w = 1 - WGS84_E2 * s * s
    return (_A_1_E2 / w ** 1.5 * _K_OFFSET,
            WGS84_A / math.sqrt(w) * math.cos(phi) * _K_OFFSET)


@functools.lru_cache(maxsize=1024)
def local_tangent_scales(lat_deg: float) -> tuple[Scale, Scale]:
    """Scales of OffsetLL-B18 latitude / longitude offsets in metres north / east [m].

    The LSBs are those of :func:`local_tangent_lsbs` at latitude ``lat_deg`` [deg], each a
    fixed float, so counts -> metres -> counts is exact. Building them takes exact fractions:
    convert through :class:`LocalTangent`, which gives the same values, and keep these for
    their error messages.
    """
    north, east = local_tangent_lsbs(lat_deg)
    return (replace(LAT_OFFSET, unit="m", lsb=Fraction(north)),
            replace(LON_OFFSET, unit="m", lsb=Fraction(east)))


_OFFSET_LO, _OFFSET_UNAVAILABLE = LAT_OFFSET.lo, LAT_OFFSET.unavailable  # both -131072
_OFFSET_MAX = LAT_OFFSET.vhi  # values: -_OFFSET_MAX .. _OFFSET_MAX, saturating at both ends
assert _OFFSET_LO == _OFFSET_UNAVAILABLE == -_OFFSET_MAX - 1 == LON_OFFSET.lo
assert (LAT_OFFSET.sat_lo and LAT_OFFSET.sat_hi and LON_OFFSET.sat_lo and LON_OFFSET.sat_hi
        and LON_OFFSET.vhi == _OFFSET_MAX and not LAT_OFFSET.aliases)


class LocalTangent:
    """Path history offsets in metres at one latitude: a frame's own, worked out per frame.

    Converts OffsetLL-B18 ``(latOffset, lonOffset)`` counts (1e-7 deg) to metres north / east
    [m] and back, exactly as the scales of :func:`local_tangent_scales` do (same doubles, same
    counts, same errors), but from two float LSBs (:func:`local_tangent_lsbs`), so that a new
    latitude costs a few float operations: plain ints and floats are converted here (a
    product or quotient each), anything else (ties, other number types, errors) is left to
    those scales, built only then. Errors name the un-indexed ``crumbData.latOffset`` /
    ``crumbData.lonOffset`` paths.

    Attributes:
        lat_deg: the latitude [deg].
        north_lsb, east_lsb: metres north / east [m] of one count.
    """

    __slots__ = ("lat_deg", "north_lsb", "east_lsb")

    def __init__(self, lat_deg: float) -> None:
        self.lat_deg = lat_deg
        self.north_lsb, self.east_lsb = local_tangent_lsbs(lat_deg)

    def scales(self) -> tuple[Scale, Scale]:
        """The north / east scales at this latitude (:func:`local_tangent_scales`)."""
        return local_tangent_scales(self.lat_deg)

    def to_metres(self, lat_c: int, lon_c: int) -> tuple[float | None, float | None]:
        """Metres north and east [m] of the counts; ``None`` for an unavailable one.

        Raises :class:`J2735DecodeError` for a count that is not an integer in range.
        """
        if (lat_c.__class__ is int and lon_c.__class__ is int
                and _OFFSET_LO <= lat_c <= _OFFSET_MAX and _OFFSET_LO <= lon_c <= _OFFSET_MAX):
            return (None if lat_c == _OFFSET_UNAVAILABLE else lat_c * self.north_lsb,
                    None if lon_c == _OFFSET_UNAVAILABLE else lon_c * self.east_lsb)
        north, east = self.scales()  # other int types, or the error
        return north.to_si(lat_c), east.to_si(lon_c)

    def to_counts(self, north_m: float | None, east_m: float | None) -> tuple[int, int]:
        """Counts of ``north_m`` / ``east_m`` [m], rounded to the nearest count (halves away
        from zero) and saturating at +/-131071; ``None`` gives the unavailable count.

        Raises :class:`J2735EncodeError` for a value that is not a number.
        """
        return (_metres_to_offset(north_m, self.north_lsb, self, 0),
                _metres_to_offset(east_m, self.east_lsb, self, 1))


def _metres_to_offset(x: float | None, lsb: float, tangent: LocalTangent, k: int) -> int:
    """Count of ``x`` [m] at ``lsb`` m per count, as the ``k``-th scale of ``tangent`` gives
    (it takes over for ties and anything but a plain float, int or ``None``)."""
    if x is None:
        return _OFFSET_UNAVAILABLE
    cls = x.__class__
    if cls is float:
        n = _nearest(x / lsb)
        if n is None:
            return tangent.scales()[k].to_count(x)
    elif cls is int:
        num, den = lsb.as_integer_ratio()
        n = _round_ratio(x * den, num)
    else:
        return tangent.scales()[k].to_count(x)
    if n > _OFFSET_MAX:
        return _OFFSET_MAX
    if n < -_OFFSET_MAX:
        return -_OFFSET_MAX
    return n
