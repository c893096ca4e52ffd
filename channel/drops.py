"""Packet-drop models: which of a broadcast frame's receivers lose it.

A :class:`DropModel` is an immutable, validated description ("bernoulli:p=0.3"); binding it
to a run seed gives a :class:`LinkDropper`, the per-run state that answers, for one
transmission by ``sender`` to an array of ``receivers``, which of them lose the frame::

    model = parse_drop("gilbert-elliott:loss=0.3,burst=3")
    dropper = model.bind(seed)
    lost = dropper.lost(sender=4, receivers=np.array([0, 1, 2, 3, 5]))   # bool, True = lost

Randomness. Every random choice comes from one stream per *directed link* (sender, receiver):
a ``numpy.random.Generator`` (PCG64) seeded by ``SeedSequence(entropy, spawn_key=key +
(sender, receiver))``, where ``entropy`` is the run seed and ``key`` is the model's place in
the run (``(DROP_DOMAIN,)`` when bound with an int; ``SeedSequence.spawn_key`` when bound with
a ``SeedSequence``; ``+ (0,)`` / ``+ (1,)`` for the two sides of a :class:`Compose`). The
k-th decision of a link therefore depends only on the seed, the link and k: adding a receiver
or a vehicle, or changing the order of receivers, leaves every other link's decisions
unchanged. Streams are created lazily, on a link's first decision, and draw uniforms in
blocks of :data:`BLOCK` per link, so :meth:`LinkDropper.lost` is vectorised over receivers
(gather the next uniform of each receiver's link by fancy indexing; refill exhausted rows).
The global NumPy RNG is never used.

Conventions. Vehicle ids are non-negative ints, in practice the indices 0..n-1 of the
scenario's vehicles (the link table is a dense int32 array of (max sender + 1) x (max
receiver + 1), and each link holds a block of BLOCK float64: 80 MB for 200 vehicles
all-to-all); a receiver array holds distinct ids, not
the sender. Every model consumes exactly one decision per link per transmission, whether or
not the frame is lost, so a :class:`Compose` sees each side's own sequence. The Markov and
trace models advance per *packet* of the link, not per unit of time.

Spec grammar (:func:`parse_drop`)::

    none
    bernoulli:p=P
    gilbert-elliott:loss=L,burst=B        (or p=..,r=..[,h_good=..][,h_bad=..])
    distance[:name=value,...]             (see :class:`Distance`)
    trace:FILE   |   trace:file=FILE,missing=receive|lose|error
    A+B[+C...]                            (lost if any part loses it; every part
                                           names a model: no empty side of '+'; a
                                           trace FILE may hold a '+' not followed by
                                           a model name)

``model.spec`` is the canonical text with every parameter spelled out; it parses back to an
equal model. :data:`DROP_MODELS_VERSION` versions the behaviour behind the specs, for result
metadata.
"""

from __future__ import annotations

import csv
import hashlib
import logging
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import lru_cache, reduce
from itertools import islice
from pathlib import Path
from typing import ClassVar

import numpy as np

from .errors import ChannelError, DropSpecError

__all__ = [
    "BLOCK",
    "DROP_DOMAIN",
    "DROP_MODELS_VERSION",
    "Bernoulli",
    "Compose",
    "Distance",
    "DropModel",
    "GilbertElliott",
    "LinkDropper",
    "NoDrop",
    "Trace",
    "parse_drop",
]

#: Version of the drop models' behaviour (streams, decision order); bump when a same-seed run
#: would give different decisions.
DROP_MODELS_VERSION = 1

#: Uniforms drawn per link stream at a time.
BLOCK = 256

#: First spawn-key word of the drop streams when :meth:`DropModel.bind` is given an int seed
#: ("drop" in ASCII), so they cannot collide with other streams a run derives from its seed.
DROP_DOMAIN = 0x64726F70

#: The project's log (the CLI shows its info lines with -v).
_log = logging.getLogger("v2vsim.channel")

#: Speed of light [m/s].
_C = 299_792_458.0


# --------------------------------------------------------------------------- interface


class DropModel(ABC):
    """An immutable, validated drop model. Subclasses are frozen dataclasses."""

    #: True when :meth:`LinkDropper.lost` needs ``positions_m``.
    needs_positions: ClassVar[bool] = False

    @property
    @abstractmethod
    def spec(self) -> str:
        """Canonical spec text, every parameter spelled out; ``parse_drop(m.spec) == m``."""

    def bind(self, seed: int | np.random.SeedSequence) -> LinkDropper:
        """The per-run state of this model, its link streams derived from ``seed``."""
        entropy, key = _seed_root(seed)
        return self._bind(entropy, key)

    @abstractmethod
    def _bind(self, entropy: int | tuple, key: tuple[int, ...]) -> LinkDropper:
        ...

    def __str__(self) -> str:
        return self.spec


class LinkDropper(ABC):
    """Per-run state of one drop model: one random stream (and state) per directed link."""

    @abstractmethod
    def lost(self, sender: int, receivers: np.ndarray,
             positions_m: np.ndarray | None = None) -> np.ndarray:
        """Which receivers lose one transmission by ``sender``.

        Args:
            sender: the transmitting vehicle's id (>= 0).
            receivers: int array of shape (n_receivers,), distinct ids (>= 0), not ``sender``.
            positions_m: array of shape (n_vehicles, 2), ENU east/north [m] of every vehicle at
                the time of the transmission (row = vehicle id); only models with
                ``needs_positions`` read it.

        Returns:
            bool array of shape (n_receivers,): True = lost.
        """

    def prepare(self, vehicles: np.ndarray) -> None:
        """Called once by the :class:`~channel.medium.Medium`, before the first
        transmission, with the run's vehicle ids (int array, ascending, distinct): every
        directed link between two of them is the run's. A model that cannot serve that run
        refuses it here with a :class:`ChannelError`, before anything is simulated. The
        default accepts any run."""


def _seed_root(seed: int | np.random.SeedSequence) -> tuple[int | tuple, tuple[int, ...]]:
    if isinstance(seed, np.random.SeedSequence):
        return seed.entropy, tuple(int(k) for k in seed.spawn_key)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ChannelError(f"seed must be a non-negative int or a numpy SeedSequence, "
                           f"got {seed!r}")
    if seed < 0:
        raise ChannelError(f"seed must be >= 0, got {seed}")
    return int(seed), (DROP_DOMAIN,)


# --------------------------------------------------------------------------- link streams


class _LinkStreams:
    """Lazily created per-link uniform streams, buffered in blocks.

    ``width`` uniforms per decision; ``n_init`` uniforms drawn once when a link's stream is
    created (before its first block), e.g. for a stationary initial state.
    """

    def __init__(self, entropy: int | tuple, key: tuple[int, ...], width: int = 1,
                 n_init: int = 0, block: int = BLOCK) -> None:
        self._entropy = entropy
        self._key = key
        self._width = width
        self._n_init = n_init
        self._block = block
        self._row_of = np.full((0, 0), -1, dtype=np.int32)
        self._gens: list[np.random.Generator] = []
        # Block-major layout, buf[j, row] = the row's j-th uniform of its current block: the
        # links of one sender are created together, so one transmission reads neighbours.
        self._tail = () if width == 1 else (width,)
        self._buf = np.empty((block, 0, *self._tail))
        self._cursor = np.empty(0, dtype=np.int64)
        self.init = np.empty((0, max(n_init, 1)))
        self.n_rows = 0
        # sender -> (receivers array, row slice) for the links created all at once, in one
        # run of rows, for one receivers array (the medium passes the same array every
        # time): their cursors move in lockstep, so a decision reads a slice, not a gather.
        # Any other access to a sender's links drops its entry (the slow path is general).
        self._lanes: dict[int, tuple[np.ndarray, slice]] = {}
        self._seen: set[int] = set()  # senders with links outside a lane

    @property
    def capacity(self) -> int:
        return self._cursor.size

    def rows(self, sender: int, receivers: np.ndarray
             ) -> tuple[np.ndarray | slice, np.ndarray | slice | None]:
        """Row index of each link (sender, receiver), creating missing streams.

        Returns (rows, new) with ``new`` the rows created by this call, or None. ``rows``
        (and ``new``) may be a slice: index with them, don't iterate.
        """
        lane = self._lanes.get(sender)
        if lane is not None:
            if lane[0] is receivers:
                return lane[1], None
            del self._lanes[sender]
        ro = self._row_of
        if receivers.size == 0:
            return np.empty(0, dtype=np.int32), None
        if sender < 0 or receivers.min() < 0:
            raise ChannelError(f"vehicle ids must be >= 0, got sender {sender} and receivers "
                               f"down to {receivers.min()}")
        top = int(receivers.max())
        if sender >= ro.shape[0] or top >= ro.shape[1]:
            ns = ro.shape[0] if sender < ro.shape[0] else max(sender + 1, 2 * ro.shape[0], 16)
            nr = ro.shape[1] if top < ro.shape[1] else max(top + 1, 2 * ro.shape[1], 16)
            grown = np.full((ns, nr), -1, dtype=np.int32)
            grown[:ro.shape[0], :ro.shape[1]] = ro
            self._row_of = ro = grown
        rows = ro[sender, receivers]
        missing = rows < 0
        if not missing.any():
            return rows, None
        new = self._create(int(sender), receivers[missing])
        rows[missing] = new
        if missing.all() and sender not in self._seen:
            lane = slice(int(new[0]), int(new[-1]) + 1)
            self._lanes[int(sender)] = (receivers, lane)
            return lane, lane
        self._seen.add(int(sender))
        return rows, new

    def _create(self, sender: int, receivers: np.ndarray) -> np.ndarray:
        first = self.n_rows
        need = first + receivers.size
        if need > self.capacity:
            cap = max(need, 2 * self.capacity, 64)
            buf = np.empty((self._block, cap, *self._tail))
            buf[:, :first] = self._buf[:, :first]
            cursor = np.zeros(cap, dtype=np.int64)
            cursor[:first] = self._cursor[:first]
            init = np.empty((cap, self.init.shape[1]))
            init[:first] = self.init[:first]
            self._buf, self._cursor, self.init = buf, cursor, init
        rows = np.arange(first, need, dtype=np.int32)
        fresh = np.empty((rows.size, self._block, *self._tail))
        for i, (row, receiver) in enumerate(zip(rows.tolist(), receivers.tolist())):
            ss = np.random.SeedSequence(self._entropy, spawn_key=self._key + (sender, receiver))
            gen = np.random.Generator(np.random.PCG64(ss))
            if self._n_init:
                self.init[row, :self._n_init] = gen.random(self._n_init)
            gen.random(out=fresh[i])
            self._gens.append(gen)
            self._row_of[sender, receiver] = row
        self._buf[:, first:need] = fresh.swapaxes(0, 1)
        self._cursor[first:need] = 0
        self.n_rows = need
        return rows

    def draw(self, rows: np.ndarray | slice) -> np.ndarray:
        """The next decision's uniforms of each row: shape (n,) or (n, width)."""
        if isinstance(rows, slice):
            return self._draw_lane(rows)
        c = self._cursor[rows]
        u = self._buf[c, rows]
        c += 1
        self._cursor[rows] = c
        full = c == self._block
        if full.any():
            done = rows[full]
            fresh = np.empty((done.size, self._block, *self._tail))
            gens = self._gens
            for i, row in enumerate(done.tolist()):
                gens[row].random(out=fresh[i])
            self._buf[:, done] = fresh.swapaxes(0, 1)
            self._cursor[done] = 0
        return u

    def _draw_lane(self, lane: slice) -> np.ndarray:
        c = int(self._cursor[lane.start])
        u = self._buf[c, lane].copy()
        c += 1
        if c == self._block:
            n = lane.stop - lane.start
            fresh = np.empty((n, self._block, *self._tail))
            gens = self._gens
            for i, row in enumerate(range(lane.start, lane.stop)):
                gens[row].random(out=fresh[i])
            self._buf[:, lane] = fresh.swapaxes(0, 1)
            c = 0
        self._cursor[lane] = c
        return u


# --------------------------------------------------------------------------- validation


def _fmt(x: float) -> str:
    """Shortest exact text of a number: 3 for 3.0, 0.3 for 0.3."""
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def _number(model: str, name: str, value: object) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise DropSpecError(f"{model}: {name} must be a number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise DropSpecError(f"{model}: {name} must be a number, got {value!r}") from None
    if math.isnan(x):
        raise DropSpecError(f"{model}: {name} must be a number, got nan")
    return x


def _prob(model: str, name: str, value: object) -> float:
    x = _number(model, name, value)
    if not 0.0 <= x <= 1.0:
        raise DropSpecError(f"{model}: {name} must be in [0, 1], got {_fmt(x)}")
    return x


def _finite(model: str, name: str, value: object, *, gt: float | None = None,
            ge: float | None = None) -> float:
    x = _number(model, name, value)
    if not math.isfinite(x):
        raise DropSpecError(f"{model}: {name} must be finite, got {x}")
    if gt is not None and not x > gt:
        raise DropSpecError(f"{model}: {name} must be > {_fmt(gt)}, got {_fmt(x)}")
    if ge is not None and not x >= ge:
        raise DropSpecError(f"{model}: {name} must be >= {_fmt(ge)}, got {_fmt(x)}")
    return x


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- none


@dataclass(frozen=True)
class NoDrop(DropModel):
    """The ideal channel: nothing is lost. Spec ``none``."""

    @property
    def spec(self) -> str:
        return "none"

    def _bind(self, entropy, key) -> LinkDropper:
        return _NoDropper()


class _NoDropper(LinkDropper):
    def lost(self, sender, receivers, positions_m=None):
        return np.zeros(len(receivers), dtype=bool)


# --------------------------------------------------------------------------- bernoulli


@dataclass(frozen=True)
class Bernoulli(DropModel):
    """Independent loss: each link loses each frame with probability ``p``.

    Loss runs are geometric: P(run = l) = p^(l-1) (1 - p), mean 1 / (1 - p).
    Spec ``bernoulli:p=P``.
    """

    p: float

    def __post_init__(self) -> None:
        _set(self, "p", _prob("bernoulli", "p", self.p))

    @property
    def spec(self) -> str:
        return f"bernoulli:p={_fmt(self.p)}"

    @property
    def loss_rate(self) -> float:
        return self.p

    @property
    def mean_burst(self) -> float:
        """Mean length of a run of consecutive losses (inf when p = 1)."""
        return math.inf if self.p == 1.0 else 1.0 / (1.0 - self.p)

    def _bind(self, entropy, key) -> LinkDropper:
        return _BernoulliDropper(self.p, _LinkStreams(entropy, key))


class _BernoulliDropper(LinkDropper):
    def __init__(self, p: float, streams: _LinkStreams) -> None:
        self._p = p
        self._streams = streams

    def lost(self, sender, receivers, positions_m=None):
        rows, _ = self._streams.rows(sender, receivers)
        return self._streams.draw(rows) < self._p


# --------------------------------------------------------------------------- gilbert-elliott


@dataclass(frozen=True)
class GilbertElliott(DropModel):
    """Two-state Markov loss (Gilbert-Elliott), advanced once per packet of the link.

    States good (G) and bad (B); ``p`` = P(G -> B), ``r`` = P(B -> G); a packet is lost with
    probability ``h_good`` in G and ``h_bad`` in B. (These are *loss* probabilities; the
    classic notation's k and h are the success probabilities 1 - h_good and 1 - h_bad.)
    Each link starts in a state drawn from the stationary distribution pi_B = p / (p + r).
    The decision for packet k uses state k; then the state moves to k + 1.

    The default h_good = 0, h_bad = 1 is the simple Gilbert model, where losses are exactly
    the bad sojourns: loss rate pi_B, mean burst 1 / r. Build it from those with
    :meth:`from_loss_burst` (spec ``gilbert-elliott:loss=L,burst=B``); the four-parameter
    form is also accepted as ``gilbert-elliott:p=..,r=..,h_good=..,h_bad=..``.
    """

    p: float
    r: float
    h_good: float = 0.0
    h_bad: float = 1.0
    # The (loss, burst) the model was built from, kept for its spec; not part of equality.
    _loss_burst: tuple[float, float] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        m = "gilbert-elliott"
        for name in ("p", "r", "h_good", "h_bad"):
            _set(self, name, _prob(m, name, getattr(self, name)))
        if self.p + self.r == 0.0:
            raise DropSpecError(f"{m}: p and r cannot both be 0 (no stationary state), "
                                f"got p=0, r=0")

    @classmethod
    def from_loss_burst(cls, loss: float, burst: float) -> GilbertElliott:
        """The simple Gilbert model with mean loss rate ``loss`` and mean burst ``burst``.

        r = 1 / burst and pi_B = loss give p = loss / (burst (1 - loss)), which must be <= 1:
        burst >= loss / (1 - loss).
        """
        m = "gilbert-elliott"
        loss = _prob(m, "loss", loss)
        burst = _finite(m, "burst", burst, ge=1.0)
        if loss == 1.0:
            raise DropSpecError(f"{m}: loss must be < 1 (loss 1 needs an endless burst), "
                                f"got 1")
        need = loss / (1.0 - loss)
        if burst < need:
            raise DropSpecError(f"{m}: loss={_fmt(loss)} needs burst >= loss/(1-loss) = "
                                f"{need:.6g}, got burst={_fmt(burst)}")
        r = 1.0 / burst
        p = min(1.0, loss * r / (1.0 - loss))
        return cls(p, r, 0.0, 1.0, _loss_burst=(loss, burst))

    @property
    def spec(self) -> str:
        if self._loss_burst is not None:
            loss, burst = self._loss_burst
            return f"gilbert-elliott:loss={_fmt(loss)},burst={_fmt(burst)}"
        return (f"gilbert-elliott:p={_fmt(self.p)},r={_fmt(self.r)},"
                f"h_good={_fmt(self.h_good)},h_bad={_fmt(self.h_bad)}")

    @property
    def pi_bad(self) -> float:
        """Stationary probability of the bad state, p / (p + r)."""
        return self.p / (self.p + self.r)

    @property
    def loss_rate(self) -> float:
        """Stationary loss rate, pi_G h_good + pi_B h_bad."""
        pb = self.pi_bad
        return (1.0 - pb) * self.h_good + pb * self.h_bad

    @property
    def mean_burst(self) -> float:
        """Mean length of a run of consecutive losses in the stationary chain.

        For a stationary binary sequence, mean run of 1s = P(X_k = 1) / P(X_k = 1, X_k+1 = 0).
        """
        pb = self.pi_bad
        pi = np.array([1.0 - pb, pb])
        h = np.array([self.h_good, self.h_bad])
        t = np.array([[1.0 - self.p, self.p], [self.r, 1.0 - self.r]])
        end = float(np.sum(pi[:, None] * h[:, None] * t * (1.0 - h)[None, :]))
        return math.inf if end == 0.0 else self.loss_rate / end

    def _bind(self, entropy, key) -> LinkDropper:
        simple = self.h_good in (0.0, 1.0) and self.h_bad in (0.0, 1.0)
        streams = _LinkStreams(entropy, key, width=1 if simple else 2, n_init=1)
        return _GEDropper(self, simple, streams)


class _GEDropper(LinkDropper):
    def __init__(self, model: GilbertElliott, simple: bool, streams: _LinkStreams) -> None:
        self._simple = simple
        self._pi_bad = model.pi_bad
        self._stay_bad = 1.0 - model.r
        self._p = model.p
        self._h = np.array([model.h_good, model.h_bad])
        self._lose_good = model.h_good == 1.0
        self._lose_bad = model.h_bad == 1.0
        self._streams = streams
        self._bad = np.zeros(0, dtype=bool)

    def lost(self, sender, receivers, positions_m=None):
        st = self._streams
        rows, new = st.rows(sender, receivers)
        if new is not None:
            if self._bad.size < st.capacity:
                grown = np.zeros(st.capacity, dtype=bool)
                grown[:self._bad.size] = self._bad
                self._bad = grown
            self._bad[new] = st.init[new, 0] < self._pi_bad
        u = st.draw(rows)
        bad = self._bad[rows]
        if self._simple:
            if self._lose_bad and not self._lose_good:
                lost = bad.copy()
            else:
                lost = np.where(bad, self._lose_bad, self._lose_good)
            u_move = u
        else:
            lost = u[:, 0] < self._h[bad.astype(np.intp)]
            u_move = u[:, 1]
        self._bad[rows] = u_move < np.where(bad, self._stay_bad, self._p)
        return lost


# --------------------------------------------------------------------------- distance


def _gammainc(a: float, x: np.ndarray) -> np.ndarray:
    """Regularized lower incomplete gamma P(a, x) for x >= 0 (series below a + 1, Lentz
    continued fraction above), to about 1e-14."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    lg = math.lgamma(a)
    s = x < a + 1.0
    with np.errstate(divide="ignore"):
        xs = x[s]
        term = np.full_like(xs, 1.0 / a)
        total = term.copy()
        ap = a
        for _ in range(1000):
            ap += 1.0
            term = term * xs / ap
            total += term
            if np.all(term <= total * 1e-17):
                break
        out[s] = total * np.exp(-xs + a * np.log(xs) - lg)
        xc = x[~s]
        tiny = 1e-300
        b = xc + 1.0 - a
        c = np.full_like(xc, 1.0 / tiny)
        d = 1.0 / b
        h = d.copy()
        for i in range(1, 1000):
            an = -i * (i - a)
            b = b + 2.0
            d = an * d + b
            d = np.where(np.abs(d) < tiny, tiny, d)
            c = b + an / c
            c = np.where(np.abs(c) < tiny, tiny, c)
            d = 1.0 / d
            delta = d * c
            h = h * delta
            if np.all(np.abs(delta - 1.0) < 1e-16):
                break
        out[~s] = 1.0 - np.exp(-xc + a * np.log(xc) - lg) * h
    return out


#: log(x) grid of the Nakagami tables: x from e^-28 (~7e-13) to e^9 (~8100).
_LX = np.linspace(-28.0, 9.0, 1 << 15)


@lru_cache(maxsize=16)
def _gamma_table(m: float) -> np.ndarray:
    return _gammainc(m, np.exp(_LX))


def _nakagami_loss(m: float, y: np.ndarray) -> np.ndarray:
    """P(X < y) for Nakagami-m power fading X ~ Gamma(m, 1/m) (mean 1): P(m, m y).

    Linear interpolation in log x on a table (abs. error < 1e-6); below the table the
    leading series term x^m e^-x / Gamma(m + 1), above it 1.
    """
    x = m * y
    with np.errstate(divide="ignore"):
        lx = np.log(x)
    out = np.interp(lx, _LX, _gamma_table(m), right=1.0)
    low = lx < _LX[0]
    if low.any():
        xl = x[low]
        out[low] = np.exp(m * lx[low] - xl - math.lgamma(m + 1.0))
    return out


_PATH_LOSS = ("log", "two-ray")
_FADING = ("nakagami", "none")


@dataclass(frozen=True)
class Distance(DropModel):
    """Loss from received power: path loss, Nakagami-m fading and a sensitivity threshold.

    A frame is lost when the faded received power P_rx X is below ``sensitivity_dbm``, where
    P_rx = tx_power_dbm - PL(d) and X ~ Gamma(m, 1/m) (Nakagami-m power, mean 1), so the loss
    probability at distance d is P(m, m S / P_rx) (regularized lower incomplete gamma, powers
    in mW). m is ``m_near`` below ``m_split_m`` and ``m_far`` beyond (Veins: 1.5, 0.75, 80 m);
    ``fading="none"`` makes it a hard threshold (lost iff P_rx < S). Distances below 1 m count
    as 1 m.

    Path loss (``path_loss``):

    - ``"log"``: PL(d) = ref_loss_db + 10 exponent log10(d / 1 m); the default ref_loss_db is
      free space at 1 m, 20 log10(4 pi f / c) (47.86 dB at 5.89 GHz).
    - ``"two-ray"``: the two-ray interference model (Sommer et al. 2012, as in Veins) with
      both antennas at ``antenna_height_m`` over a ground of relative permittivity ``eps_r``:
      PL = 20 log10(4 pi d_los / lambda) - 20 log10|1 + Gamma e^(i phi)|, with d_los and d_ref
      the direct and reflected path lengths, phi = 2 pi (d_los - d_ref) / lambda and Gamma the
      reflection coefficient (sin t - sqrt(eps_r - cos^2 t)) / (sin t + sqrt(eps_r - cos^2 t)).

    Spec ``distance:model=log,exponent=2,ref_loss=..,freq=5.89e9,tx_power=20,
    sensitivity=-89,fading=nakagami,m_near=1.5,m_far=0.75,m_split=80`` (any subset; two-ray
    takes ``height`` and ``eps_r`` instead of ``exponent`` and ``ref_loss``).
    """

    needs_positions: ClassVar[bool] = True

    path_loss: str = "log"
    exponent: float = 2.0                 # log-distance exponent [-]
    ref_loss_db: float | None = None      # path loss at 1 m [dB]; None = free space
    freq_hz: float = 5.89e9               # carrier [Hz] (DSRC channel 178)
    tx_power_dbm: float = 20.0            # transmit power incl. antenna gains [dBm]
    sensitivity_dbm: float = -89.0        # reception threshold [dBm] (Veins default)
    fading: str = "nakagami"
    m_near: float = 1.5                   # Nakagami m below m_split_m [-]
    m_far: float = 0.75                   # Nakagami m from m_split_m on [-]
    m_split_m: float = 80.0               # [m]
    antenna_height_m: float = 1.895       # two-ray antenna height [m] (Veins default)
    eps_r: float = 1.02                   # two-ray ground relative permittivity [-]

    def __post_init__(self) -> None:
        m = "distance"
        if self.path_loss not in _PATH_LOSS:
            raise DropSpecError(f"distance: model must be one of {', '.join(_PATH_LOSS)}, "
                                f"got {self.path_loss!r}")
        if self.fading not in _FADING:
            raise DropSpecError(f"distance: fading must be one of {', '.join(_FADING)}, "
                                f"got {self.fading!r}")
        _set(self, "exponent", _finite(m, "exponent", self.exponent, gt=0.0))
        _set(self, "freq_hz", _finite(m, "freq", self.freq_hz, gt=0.0))
        if self.ref_loss_db is None:
            _set(self, "ref_loss_db", 20.0 * math.log10(4.0 * math.pi * self.freq_hz / _C))
        _set(self, "ref_loss_db", _finite(m, "ref_loss", self.ref_loss_db))
        _set(self, "tx_power_dbm", _finite(m, "tx_power", self.tx_power_dbm))
        _set(self, "sensitivity_dbm", _finite(m, "sensitivity", self.sensitivity_dbm))
        _set(self, "m_near", _finite(m, "m_near", self.m_near, ge=0.5))
        _set(self, "m_far", _finite(m, "m_far", self.m_far, ge=0.5))
        _set(self, "m_split_m", _finite(m, "m_split", self.m_split_m, ge=0.0))
        _set(self, "antenna_height_m", _finite(m, "height", self.antenna_height_m, gt=0.0))
        _set(self, "eps_r", _finite(m, "eps_r", self.eps_r, ge=1.0))

    @property
    def spec(self) -> str:
        parts = [f"model={self.path_loss}"]
        if self.path_loss == "log":
            parts += [f"exponent={_fmt(self.exponent)}", f"ref_loss={_fmt(self.ref_loss_db)}"]
        else:
            parts += [f"height={_fmt(self.antenna_height_m)}", f"eps_r={_fmt(self.eps_r)}"]
        parts += [f"freq={_fmt(self.freq_hz)}", f"tx_power={_fmt(self.tx_power_dbm)}",
                  f"sensitivity={_fmt(self.sensitivity_dbm)}", f"fading={self.fading}"]
        if self.fading == "nakagami":
            parts += [f"m_near={_fmt(self.m_near)}", f"m_far={_fmt(self.m_far)}",
                      f"m_split={_fmt(self.m_split_m)}"]
        return "distance:" + ",".join(parts)

    def path_loss_db(self, d_m: np.ndarray) -> np.ndarray:
        """Path loss [dB] at distances ``d_m`` [m] (array of any shape)."""
        d = np.maximum(np.asarray(d_m, dtype=float), 1.0)
        if self.path_loss == "log":
            return self.ref_loss_db + 10.0 * self.exponent * np.log10(d)
        lam = _C / self.freq_hz
        ht = self.antenna_height_m
        d_los = np.sqrt(d * d)  # equal heights: the direct path is horizontal
        d_ref = np.sqrt(d * d + (2.0 * ht) ** 2)
        sin_t = 2.0 * ht / d_ref
        cos_t = d / d_ref
        root = np.sqrt(self.eps_r - cos_t * cos_t)
        gamma = (sin_t - root) / (sin_t + root)
        phi = 2.0 * math.pi * (d_los - d_ref) / lam
        gain = np.abs(1.0 + gamma * np.exp(1j * phi))
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(4.0 * math.pi * d_los / lam) - 20.0 * np.log10(gain)

    def loss_probability(self, d_m: np.ndarray) -> np.ndarray:
        """Expected loss probability at distances ``d_m`` [m] (array of shape (n,))."""
        d = np.atleast_1d(np.asarray(d_m, dtype=float))
        y = 10.0 ** ((self.sensitivity_dbm - self.tx_power_dbm + self.path_loss_db(d)) / 10.0)
        if self.fading == "none":
            return (y > 1.0).astype(float)
        out = np.empty_like(y)
        near = d < self.m_split_m
        if near.any():
            out[near] = _nakagami_loss(self.m_near, y[near])
        far = ~near
        if far.any():
            out[far] = _nakagami_loss(self.m_far, y[far])
        return out

    def _bind(self, entropy, key) -> LinkDropper:
        if self.fading == "nakagami":
            _gamma_table(self.m_near), _gamma_table(self.m_far)
        return _DistanceDropper(self, _LinkStreams(entropy, key))


class _DistanceDropper(LinkDropper):
    def __init__(self, model: Distance, streams: _LinkStreams) -> None:
        self._model = model
        self._streams = streams

    def lost(self, sender, receivers, positions_m=None):
        if positions_m is None:
            raise ChannelError("distance: lost() needs positions_m, the (n_vehicles, 2) ENU "
                               "positions [m]")
        rows, _ = self._streams.rows(sender, receivers)
        u = self._streams.draw(rows)
        pos = np.asarray(positions_m, dtype=float)
        delta = pos[receivers, :2] - pos[sender, :2]
        d = np.hypot(delta[:, 0], delta[:, 1])
        return u < self._model.loss_probability(d)


# --------------------------------------------------------------------------- trace


_MISSING = ("receive", "lose", "error")


@dataclass(frozen=True)
class Trace(DropModel):
    """Replay recorded per-link reception sequences.

    File format: CSV with the header ``sender,receiver,received`` and one row per directed
    link: two non-negative int vehicle ids and a string of ``1`` (received) and ``0`` (lost),
    one character per packet of that link, e.g. ``3,7,1110111101``. Blank lines and lines
    starting with ``#`` are ignored; a link may appear once. The k-th transmission on a link
    replays character k mod len: a sequence that runs out wraps around. Links absent from the
    file follow ``missing``: ``"receive"`` (default, nothing lost), ``"lose"`` (all lost) or
    ``"error"`` (a :class:`ChannelError`): a trace of a real log (``v2v channel trace``)
    holds only the links to its host, so some links missing is expected. A file with no
    links is refused when read, and a run none of whose links is in the file is refused
    before it starts (:meth:`LinkDropper.prepare`): its ids are not the run's, and nothing
    would be replayed. Deterministic: the seed is not used.

    Spec ``trace:FILE`` or ``trace:file=FILE,missing=lose``; a relative FILE is read from
    ``base_dir``. ``digest`` is the SHA-256 of the file, for result metadata.
    """

    path: str
    missing: str = "receive"
    links: dict = field(init=False, compare=False, repr=False)
    digest: str = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.missing not in _MISSING:
            raise DropSpecError(f"trace: missing must be one of {', '.join(_MISSING)}, "
                                f"got {self.missing!r}")
        path = Path(self.path)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise DropSpecError(f"trace: cannot read {self.path}: {exc.strerror or exc}") \
                from None
        _set(self, "digest", hashlib.sha256(raw).hexdigest())
        _set(self, "links", _read_trace(self.path, raw.decode("utf-8", errors="replace")))

    @property
    def spec(self) -> str:
        if self.missing == "receive" and "," not in self.path and "=" not in self.path:
            return f"trace:{self.path}"
        return f"trace:file={self.path},missing={self.missing}"

    def _bind(self, entropy, key) -> LinkDropper:
        return _TraceDropper(self)


def _read_trace(name: str, text: str) -> dict[tuple[int, int], np.ndarray]:
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1)
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DropSpecError(f"trace: {name} is empty (expected the header "
                            f"sender,receiver,received)")
    header = [c.strip() for c in lines[0][1].split(",")]
    if header != ["sender", "receiver", "received"]:
        raise DropSpecError(f"trace: {name} line {lines[0][0]}: header must be "
                            f"sender,receiver,received, got {lines[0][1].strip()!r}")
    links: dict[tuple[int, int], np.ndarray] = {}
    for (lineno, _), row in zip(lines[1:], csv.reader(ln for _, ln in lines[1:])):
        where = f"trace: {name} line {lineno}"
        if len(row) != 3:
            raise DropSpecError(f"{where}: expected 3 fields sender,receiver,received, "
                                f"got {len(row)}")
        try:
            s, r = int(row[0]), int(row[1])
        except ValueError:
            raise DropSpecError(f"{where}: sender and receiver must be ints, got "
                                f"{row[0].strip()!r}, {row[1].strip()!r}") from None
        if s < 0 or r < 0:
            raise DropSpecError(f"{where}: vehicle ids must be >= 0, got {s}, {r}")
        seq = row[2].strip()
        if not seq or set(seq) - {"0", "1"}:
            raise DropSpecError(f"{where}: received must be a non-empty string of 0 and 1, "
                                f"got {seq[:40]!r}")
        if (s, r) in links:
            raise DropSpecError(f"{where}: link {s}->{r} appears twice")
        links[(s, r)] = np.frombuffer(seq.encode(), dtype=np.uint8) == ord("0")
    if not links:
        raise DropSpecError(f"trace: {name}: no links (header only; expected one row "
                            f"sender,receiver,received per link, e.g. 0,1,1101)")
    return links


class _TraceDropper(LinkDropper):
    def __init__(self, model: Trace) -> None:
        self._path = model.path
        self._missing = model.missing
        keys = sorted(model.links)
        self._keys = keys
        seqs = [model.links[k] for k in keys]
        self._all = np.concatenate(seqs) if seqs else np.zeros(0, dtype=bool)
        lengths = np.array([s.size for s in seqs], dtype=np.int64)
        self._length = lengths
        self._offset = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        self._cursor = np.zeros(len(keys), dtype=np.int64)
        # per sender: its receivers' ids (sorted, as keys are) and their link indices
        self._table: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for i, (s, r) in enumerate(keys):
            recv, idx = self._table.setdefault(s, ([], []))
            recv.append(r)
            idx.append(i)
        self._table = {s: (np.array(r, dtype=np.int64), np.array(i, dtype=np.int64))
                       for s, (r, i) in self._table.items()}

    def prepare(self, vehicles):
        """Refuse a run none of whose links is in the trace (its ids are not the run's, so
        nothing would be replayed); log how many of the run's links it lacks, which follow
        ``missing`` (a trace of a real log holds only the links to its host: partial
        coverage is expected)."""
        ids = set(np.asarray(vehicles).tolist())
        n_run = len(ids) * (len(ids) - 1)
        covered = sum(1 for s, r in self._keys if s != r and s in ids and r in ids)
        if covered == 0 and n_run:
            run = _first_links((s, r) for s in sorted(ids) for r in sorted(ids) if s != r)
            raise ChannelError(
                f"trace: {self._path} has none of the run's links: it has "
                f"{len(self._keys)} link(s) ({_first_links(self._keys)}), the run has {n_run} "
                f"({run}) between its vehicles; the trace's sender and receiver ids must be "
                f"the run's vehicle ids")
        if covered < n_run:
            _log.info("trace %s covers %d of the run's %d links; the other %d follow "
                      "missing=%s", self._path, covered, n_run, n_run - covered,
                      self._missing)

    def lost(self, sender, receivers, positions_m=None):
        receivers = np.asarray(receivers)
        out = np.full(receivers.size, self._missing == "lose", dtype=bool)
        entry = self._table.get(int(sender))
        if entry is not None and receivers.size:
            recv, idx = entry
            pos = np.searchsorted(recv, receivers)
            pos = np.minimum(pos, recv.size - 1)
            found = recv[pos] == receivers
            links = idx[pos[found]]
            c = self._cursor[links]
            out[found] = self._all[self._offset[links] + c % self._length[links]]
            self._cursor[links] = c + 1
        else:
            found = np.zeros(receivers.size, dtype=bool)
        if self._missing == "error" and not found.all():
            r = int(receivers[~found][0])
            raise ChannelError(f"trace: link {int(sender)}->{r} is not in the trace "
                               f"(missing=error)")
        return out


def _first_links(links, few: int = 5) -> str:
    """``"0->1, 0->2, ..."``: the first ``few`` of the (sender, receiver) pairs ``links``."""
    shown = list(islice(links, few + 1))
    text = ", ".join(f"{s}->{r}" for s, r in shown[:few])
    return text + (", ..." if len(shown) > few else "")


# --------------------------------------------------------------------------- compose


@dataclass(frozen=True)
class Compose(DropModel):
    """A frame is lost if ``a`` or ``b`` loses it. Spec ``A+B``.

    The sides draw from separate streams (spawn keys ``+ (0,)`` and ``+ (1,)``), and both
    always decide, so each side's decisions are those it would make alone with that key.
    """

    a: DropModel
    b: DropModel

    def __post_init__(self) -> None:
        for name in ("a", "b"):
            if not isinstance(getattr(self, name), DropModel):
                raise DropSpecError(f"compose: {name} must be a DropModel, "
                                    f"got {getattr(self, name)!r}")

    @property
    def needs_positions(self) -> bool:  # type: ignore[override]
        return self.a.needs_positions or self.b.needs_positions

    @property
    def spec(self) -> str:
        return f"{self.a.spec}+{self.b.spec}"

    def _bind(self, entropy, key) -> LinkDropper:
        return _ComposeDropper(self.a._bind(entropy, key + (0,)),
                               self.b._bind(entropy, key + (1,)))


class _ComposeDropper(LinkDropper):
    def __init__(self, a: LinkDropper, b: LinkDropper) -> None:
        self._a, self._b = a, b

    def prepare(self, vehicles):
        self._a.prepare(vehicles)
        self._b.prepare(vehicles)

    def lost(self, sender, receivers, positions_m=None):
        return self._a.lost(sender, receivers, positions_m) | \
            self._b.lost(sender, receivers, positions_m)


# --------------------------------------------------------------------------- parsing


_MODELS = ("none", "bernoulli", "gilbert-elliott", "distance", "trace")

_DISTANCE_KEYS = {"model": "path_loss", "exponent": "exponent", "ref_loss": "ref_loss_db",
                  "freq": "freq_hz", "tx_power": "tx_power_dbm",
                  "sensitivity": "sensitivity_dbm", "fading": "fading", "m_near": "m_near",
                  "m_far": "m_far", "m_split": "m_split_m", "height": "antenna_height_m",
                  "eps_r": "eps_r"}
_DISTANCE_STR = {"model", "fading"}
_LOG_ONLY = {"exponent", "ref_loss"}
_TWO_RAY_ONLY = {"height", "eps_r"}
_NAKAGAMI_ONLY = {"m_near", "m_far", "m_split"}


def parse_drop(spec: str, *, base_dir: str | Path | None = None) -> DropModel:
    """The drop model of a spec (see the module doc for the grammar).

    Args:
        spec: e.g. ``"bernoulli:p=0.3"``, ``"gilbert-elliott:loss=0.3,burst=3+distance"``.
        base_dir: folder that a relative trace FILE is read from (default: the working folder).

    Raises:
        DropSpecError: one line naming the model, parameter, value and allowed range.
    """
    if not isinstance(spec, str):
        raise DropSpecError(f"drop spec must be a string, got {spec!r}")
    if not spec.strip():
        raise DropSpecError("drop spec is empty; known models: " + ", ".join(_MODELS))
    parts = _split_parts(spec.strip())
    if any(not part.strip() for part in parts):
        raise DropSpecError(f"empty drop model in {spec!r}: each side of '+' must name one "
                            f"of {', '.join(_MODELS)}")
    models = [_parse_one(part.strip(), base_dir) for part in parts]
    return reduce(Compose, models)


def _model_name(part: str) -> str:
    """The model name a spec part starts with (the text before its ':'), lower case."""
    return part.partition(":")[0].strip().lower()


def _split_parts(spec: str) -> list[str]:
    """The parts of ``A+B[+C...]``: split on every '+', then glue back to a trace part the
    pieces that do not start with a model name, so that a trace FILE may hold '+'
    (``trace:run+1.csv+bernoulli:p=0.1`` is a trace of ``run+1.csv`` and a Bernoulli).
    An empty piece (a leading, trailing or doubled '+') stays a part of its own, for the
    caller to refuse."""
    parts: list[str] = []
    for piece in spec.split("+"):
        if (parts and _model_name(parts[-1]) == "trace" and piece.strip()
                and _model_name(piece) not in _MODELS):
            parts[-1] += "+" + piece
        else:
            parts.append(piece)
    return parts


def _params(model: str, text: str, allowed: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    if not text.strip():
        return out
    for item in text.split(","):
        name, eq, value = item.partition("=")
        name = name.strip().lower()
        if not eq or not name:
            raise DropSpecError(f"{model}: parameter {item.strip()!r} is not of the form "
                                f"name=value")
        if name not in allowed:
            raise DropSpecError(f"{model}: unknown parameter {name!r}; allowed: "
                                f"{', '.join(allowed)}")
        if name in out:
            raise DropSpecError(f"{model}: parameter {name} given twice")
        out[name] = value.strip()
    return out


def _parse_one(text: str, base_dir: str | Path | None) -> DropModel:
    name, colon, rest = text.partition(":")
    name = name.strip().lower()
    if name not in _MODELS:
        raise DropSpecError(f"unknown drop model {name!r} in {text!r}; known: "
                            f"{', '.join(_MODELS)}")
    if name == "none":
        if rest.strip():
            raise DropSpecError(f"none: takes no parameters, got {rest.strip()!r}")
        return NoDrop()
    if name == "trace":
        return _parse_trace(rest.strip(), base_dir)
    if name == "bernoulli":
        prm = _params(name, rest, ["p"])
        if "p" not in prm:
            raise DropSpecError("bernoulli: missing parameter p (loss probability in [0, 1])")
        return Bernoulli(_number(name, "p", prm["p"]))
    if name == "gilbert-elliott":
        prm = _params(name, rest, ["loss", "burst", "p", "r", "h_good", "h_bad"])
        lb = {"loss", "burst"} & prm.keys()
        four = {"p", "r", "h_good", "h_bad"} & prm.keys()
        if lb and four:
            raise DropSpecError(f"{name}: give loss,burst or p,r[,h_good,h_bad], not both "
                                f"(got {', '.join(sorted(prm))})")
        if four:
            for need in ("p", "r"):
                if need not in prm:
                    raise DropSpecError(f"{name}: missing parameter {need} (in [0, 1])")
            return GilbertElliott(*(_number(name, k, prm[k]) for k in ("p", "r")),
                                  h_good=_number(name, "h_good", prm.get("h_good", 0.0)),
                                  h_bad=_number(name, "h_bad", prm.get("h_bad", 1.0)))
        for need, what in (("loss", "mean loss rate in [0, 1]"), ("burst", "mean burst >= 1")):
            if need not in prm:
                raise DropSpecError(f"{name}: missing parameter {need} ({what})")
        return GilbertElliott.from_loss_burst(_number(name, "loss", prm["loss"]),
                                              _number(name, "burst", prm["burst"]))
    # distance
    prm = _params(name, rest, list(_DISTANCE_KEYS))
    model = prm.get("model", "log")
    fading = prm.get("fading", "nakagami")
    for keys, cond, what in ((_LOG_ONLY, model != "log", "model=log"),
                             (_TWO_RAY_ONLY, model != "two-ray", "model=two-ray"),
                             (_NAKAGAMI_ONLY, fading != "nakagami", "fading=nakagami")):
        bad = sorted(keys & prm.keys()) if cond else []
        if bad and model in _PATH_LOSS and fading in _FADING:
            raise DropSpecError(f"distance: {bad[0]} applies only to {what}")
    kwargs = {_DISTANCE_KEYS[k]: (v if k in _DISTANCE_STR else _number(name, k, v))
              for k, v in prm.items()}
    return Distance(**kwargs)


def _parse_trace(rest: str, base_dir: str | Path | None) -> Trace:
    if not rest:
        raise DropSpecError("trace: missing FILE (trace:FILE or trace:file=FILE,missing=...)")
    if rest.lower().startswith("file="):
        prm = _params("trace", rest, ["file", "missing"])
        path, missing = prm["file"], prm.get("missing", "receive").lower()
        if not path:
            raise DropSpecError("trace: file must name a file, got ''")
    else:
        path, missing = rest, "receive"
    p = Path(path)
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    trace = Trace(str(p), missing)
    return trace
