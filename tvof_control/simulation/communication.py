r"""Networked links: sampled or event-triggered sending, packet loss, quantization.

Without a communication model (``simulate(..., communication=None)``) every link
carries every value continuously, with only its delay: the paper's observer. A
:class:`~tvof_control.simulation.communication.Communication` object replaces that by
time-stamped packets:

.. math::

    \dot\zeta_i = S\zeta_i(t) - K_1\Big[\sum_j w_{ij}(\sigma(t))
        \big(\zeta_i(s_{ij}) - q(\zeta_j(s_{ij}))\big)
      + \sum_k w_{ik}(\sigma(t))\big(\zeta_i(s_{ik}) - q(z_k(s_{ik}))\big)\Big],

* **senders** -- followers ``0..N-1`` send their estimate :math:`\zeta_j`, leaders
  ``N..N+M-1`` their state :math:`z_k`; packet ``m`` of a sender is its ``m``-th send,
  ``m = 0`` the send at ``t = 0`` (every agent sends then; that packet is never lost);
* **sending** -- *sampled*: every agent sends at :math:`t = mT`
  (``Communication(period=T)``); *periodic event-triggered*: agent ``j`` checks at
  :math:`t_l = lh` and sends when :math:`\|v_j(t_l) - v_j(t_{last})\|_2 \ge
  c_0 + c_1 e^{-\alpha t_l}` with :math:`v_j` its estimate or state and
  :math:`t_{last}` its last send (``Communication(check_period=h,
  trigger=EventTrigger(c0, c1, alpha))``);
* **arrival** -- a packet stamped :math:`t_s` on the link (``i`` ← ``j``) is usable from
  the first ``t`` with :math:`t - \tau_{ij}(t) \ge t_s` (the link's delay, the common
  delay when no ``LinkDelays`` are given);
* **which packet** -- :math:`s_{ij}(t)` is the stamp of the latest delivered packet
  usable at ``t`` (the latest stamp :math:`\le \max(t - \tau_{ij}(t), 0)`); the
  receiver evaluates its own estimate at the same stamp (it keeps its own past);
* **loss** -- a probability ``p`` (independent Bernoulli draws per
  ``(receiver, sender, m)``, see
  :meth:`~tvof_control.simulation.communication.Communication.is_lost` for the stream)
  or a callable ``lost(receiver, sender, m) -> bool`` (a measured loss trace);
* **quantization** -- :math:`q(v) = \Delta\,\mathrm{round}(v/\Delta)` applied to every
  sent value (numpy's rounding, half to even); the receiver's own term stays exact.

Controllers use their own current :math:`\zeta_i`; leaders evolve exactly as without
a network. The LMI certificates of this package assume continuous links: a sampled
link with delay :math:`\tau` is a delay in :math:`[0, \sigma + T]` with rate 1, which
the certificates' rate bound :math:`\delta < 1` excludes.

Examples
--------
>>> import tvof_control as tv
>>> c = tv.Communication(period=0.1, loss=0.2, seed=7, quantization=0.01)
>>> c
Communication(period=0.1, loss=0.2, seed=7, quantization=0.01)
>>> c.send_instant(3), c.is_lost(0, 1, 0), c.quantize(0.12345)
(0.30000000000000004, False, 0.12)
>>> tv.Communication.from_dict(c.to_dict()) == c
True
>>> tv.Communication(check_period=0.01, trigger=tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1))
Communication(check_period=0.01, trigger=EventTrigger(c0=0.5, c1=2.0, alpha=0.1))
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import CommunicationError, UnusedOptionWarning
from ..utils.validate import real_number

__all__ = ["Communication", "EventTrigger", "PacketCounts"]


def _number(value: Any, name: str, **kw: Any) -> float:
    return real_number(value, name, error=CommunicationError, **kw)


@dataclass(frozen=True)
class EventTrigger:
    r"""The threshold of periodic event-triggered sending,
    :math:`c_0 + c_1 e^{-\alpha t}`.

    An agent sends at a check instant :math:`t_l` when the Euclidean norm of the
    change of its value since its last send reaches the threshold. A zero threshold
    (``c0 = c1 = 0``) sends at every check: sampling at the check period.

    Parameters
    ----------
    c0, c1 : float
        Constant and decaying parts, finite and ``>= 0``.
    alpha : float
        Decay rate (1/s), finite and ``>= 0``.

    Raises
    ------
    CommunicationError
        A coefficient is negative, non-finite or not a real number (named).

    Examples
    --------
    >>> import tvof_control as tv
    >>> tr = tv.EventTrigger(c0=0.5, c1=2.0, alpha=0.1)
    >>> round(tr.threshold(0.0), 6), round(tr.threshold(10.0), 6)
    (2.5, 1.235759)
    """

    c0: float = 0.0
    c1: float = 0.0
    alpha: float = 0.0

    def __post_init__(self) -> None:
        for name in ("c0", "c1", "alpha"):
            object.__setattr__(self, name, _number(getattr(self, name), f"trigger.{name}",
                                                   nonnegative=True))

    def threshold(self, t: Any) -> Any:
        r"""The threshold :math:`c_0 + c_1 e^{-\alpha t}` at time(s) ``t`` (float or array).

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.EventTrigger(c0=1.0).threshold(3.0)
        1.0
        """
        value = self.c0 + self.c1 * np.exp(-self.alpha * np.asarray(t, dtype=float))
        return float(value) if np.ndim(value) == 0 else value

    def to_dict(self) -> dict[str, float]:
        """``{"c0": .., "c1": .., "alpha": ..}`` (JSON-ready).

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.EventTrigger(c0=0.5).to_dict()
        {'c0': 0.5, 'c1': 0.0, 'alpha': 0.0}
        """
        return {"c0": self.c0, "c1": self.c1, "alpha": self.alpha}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EventTrigger:
        """The trigger a :meth:`to_dict` mapping describes (unknown keys refused).

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.EventTrigger.from_dict({"c0": 0.5, "alpha": 0.1})
        EventTrigger(c0=0.5, c1=0.0, alpha=0.1)
        """
        if not isinstance(d, Mapping):
            raise CommunicationError(f"trigger must be a mapping with keys c0, c1, alpha "
                                     f"or an EventTrigger, got {d!r}")
        unknown = sorted(set(d) - {"c0", "c1", "alpha"})
        if unknown:
            raise CommunicationError(f"trigger: unknown key(s) {unknown}; accepted: c0, c1, "
                                     "alpha")
        return cls(**d)


_FIELDS = ("period", "check_period", "trigger", "loss", "seed", "quantization")


@dataclass(frozen=True, repr=False)
class Communication:
    r"""A communication model of every link: how agents send, what is lost, quantized.

    Exactly one sending rule: *sampled* (``period=T``) or *periodic event-triggered*
    (``check_period=h`` and ``trigger=EventTrigger(...)``). See the module
    :mod:`tvof_control.simulation.communication` for the model.

    Parameters
    ----------
    period : float, optional
        Sampling period T > 0 (s): every agent sends at ``m*T``.
    check_period : float, optional
        Check period h > 0 (s) of event-triggered sending (checks at ``l*h``).
    trigger : EventTrigger or mapping, optional
        The threshold of event-triggered sending (with ``check_period``).
    loss : float or callable, optional
        A loss probability p in [0, 1), drawn independently per
        ``(receiver, sender, m)`` (:meth:`is_lost`), or a callable
        ``lost(receiver, sender, m) -> bool`` (0-based agents: followers ``0..N-1``,
        leaders ``N..N+M-1``; ``m`` the sender's packet number). Packet 0 is never lost.
    seed : int, optional
        Non-negative seed of the loss draws; default 0 when ``loss`` is a probability
        (runs are reproducible without one). Ignored, with an
        :class:`~tvof_control.errors.UnusedOptionWarning`, otherwise.
    quantization : float, optional
        Quantization step Δ > 0 of every sent value.

    Raises
    ------
    CommunicationError
        No or two sending rules, or a field out of range (the message names it).

    Examples
    --------
    >>> import tvof_control as tv
    >>> tv.Communication(period=0.1)
    Communication(period=0.1)
    >>> tv.Communication(period=0.1, check_period=0.01)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tvof_control.errors.CommunicationError: Communication: give exactly one sending rule, ...
    """

    period: float | None = None
    check_period: float | None = field(default=None, kw_only=True)
    trigger: EventTrigger | None = field(default=None, kw_only=True)
    loss: float | Callable[[int, int, int], bool] | None = field(default=None, kw_only=True)
    seed: int | None = field(default=None, kw_only=True)
    quantization: float | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        rule = ("period=T (sampled) or check_period=h with trigger=EventTrigger(...) "
                "(event-triggered)")
        given = [n for n in ("period", "check_period") if getattr(self, n) is not None]
        if len(given) == 0:
            extra = "; trigger needs check_period=h" if self.trigger is not None else ""
            raise CommunicationError(f"Communication: give a sending rule, {rule}{extra}")
        if len(given) == 2:
            raise CommunicationError(f"Communication: give exactly one sending rule, {rule}; "
                                     "got period and check_period")
        set_ = lambda n, v: object.__setattr__(self, n, v)  # noqa: E731
        if self.period is not None:
            set_("period", _number(self.period, "period", positive=True))
            if self.trigger is not None:
                raise CommunicationError("Communication: trigger is for event-triggered "
                                         "sending (check_period=h); with period=T every "
                                         "agent sends at every m*T -- drop trigger or give "
                                         "check_period instead of period")
        else:
            set_("check_period", _number(self.check_period, "check_period", positive=True))
            if self.trigger is None:
                raise CommunicationError("Communication: check_period=h needs "
                                         "trigger=EventTrigger(c0, c1, alpha)")
            if not isinstance(self.trigger, EventTrigger):
                set_("trigger", EventTrigger.from_dict(self.trigger))
        loss = self.loss
        if loss is not None and not callable(loss):
            p = _number(loss, "loss", nonnegative=True)
            if p >= 1.0:
                raise CommunicationError(f"loss must be a probability in [0, 1) or a callable "
                                         f"lost(receiver, sender, m) -> bool, got {loss!r}")
            set_("loss", p)
            seed = 0 if self.seed is None else self.seed
            if (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
                    or seed < 0):
                raise CommunicationError(f"seed must be a non-negative int, got {self.seed!r}")
            set_("seed", int(seed))
        elif self.seed is not None:
            warnings.warn("Communication: seed is used only with a loss probability "
                          "(loss=p); ignored", UnusedOptionWarning, stacklevel=3)
            set_("seed", None)
        if self.quantization is not None:
            set_("quantization", _number(self.quantization, "quantization", positive=True))

    # -- the rules ------------------------------------------------------------------

    @property
    def event_triggered(self) -> bool:
        """True for event-triggered sending, False for sampled.

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.Communication(period=0.1).event_triggered
        False
        """
        return self.period is None

    @property
    def interval(self) -> float:
        """The period of the sending instants: T (sampled) or h (checks).

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.Communication(check_period=0.01, trigger=tv.EventTrigger()).interval
        0.01
        """
        return float(self.period if self.period is not None else self.check_period)

    def send_instant(self, m: int) -> float:
        """Instant ``m*T`` of the m-th sampling (or ``m*h`` of the m-th check).

        A product, never a running sum, so that a zero-threshold trigger at check
        period h sends at exactly the instants of sampling with T = h.

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.Communication(period=0.1).send_instant(10)
        1.0
        """
        return float(m) * self.interval

    def sends(self, t: float, value: np.ndarray, last: np.ndarray) -> bool:
        r"""Whether an agent with ``value`` at check instant ``t`` sends, its last sent
        (exact, unquantized) value being ``last``: always when sampled, else
        :math:`\|v - v_{last}\|_2 \ge c_0 + c_1 e^{-\alpha t}`.

        Examples
        --------
        >>> import numpy as np, tvof_control as tv
        >>> c = tv.Communication(check_period=0.01, trigger=tv.EventTrigger(c0=0.5))
        >>> c.sends(0.1, np.array([0.3, 0.4]), np.zeros(2))
        True
        """
        if self.trigger is None:
            return True
        d = np.asarray(value, dtype=float) - np.asarray(last, dtype=float)
        return bool(math.sqrt(float(np.dot(d, d))) >= self.trigger.threshold(t))

    def is_lost(self, receiver: int, sender: int, m: int) -> bool:
        """Whether packet ``m`` of ``sender`` is lost on its way to ``receiver``.

        Packet 0 is never lost. For a probability p the draw is exactly
        ``np.random.default_rng([seed, receiver, sender, m]).random() < p`` (0-based
        agents, followers ``0..N-1`` then leaders ``N..N+M-1``): independent of the
        order in which packets are asked for, reproducible by seed, and easy to
        replay elsewhere. A callable is asked ``lost(receiver, sender, m)`` and must
        return a bool.

        Raises
        ------
        CommunicationError
            The loss callable returned something other than a bool.

        Examples
        --------
        >>> import numpy as np, tvof_control as tv
        >>> c = tv.Communication(period=0.1, loss=0.5, seed=3)
        >>> c.is_lost(0, 2, 5) == (np.random.default_rng([3, 0, 2, 5]).random() < 0.5)
        True
        >>> tv.Communication(period=0.1, loss=lambda i, j, m: m % 5 == 1).is_lost(1, 0, 6)
        True
        """
        if m == 0 or self.loss is None:
            return False
        if callable(self.loss):
            out = self.loss(int(receiver), int(sender), int(m))
            if not isinstance(out, (bool, np.bool_)):
                raise CommunicationError(f"loss callable must return a bool for "
                                         f"(receiver={receiver}, sender={sender}, m={m}), got "
                                         f"{out!r}")
            return bool(out)
        if self.loss == 0.0:
            return False
        rng = np.random.default_rng([self.seed, int(receiver), int(sender), int(m)])
        return bool(rng.random() < self.loss)

    def quantize(self, v: Any) -> Any:
        r"""The sent value :math:`\Delta\,\mathrm{round}(v/\Delta)` (unchanged without a
        quantization step); numpy rounding, half to even.

        Examples
        --------
        >>> import numpy as np, tvof_control as tv
        >>> tv.Communication(period=0.1, quantization=0.5).quantize(np.array([0.2, 0.8]))
        array([0., 1.])
        """
        if self.quantization is None:
            return v
        d = self.quantization
        out = d * np.round(np.asarray(v, dtype=float) / d)
        return float(out) if np.ndim(out) == 0 else out

    # -- files ----------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The fields that are set, JSON-ready (the trigger as a mapping).

        Raises
        ------
        CommunicationError
            ``loss`` is a callable (a function cannot be written to a file; write its
            trace and pass it back as a callable).

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.Communication(period=0.1, quantization=0.01).to_dict()
        {'period': 0.1, 'quantization': 0.01}
        """
        if callable(self.loss):
            raise CommunicationError("Communication.to_dict: a callable loss cannot be "
                                     "written; use a loss probability (loss=p, seed=s) or "
                                     "keep the callable in Python")
        out: dict[str, Any] = {}
        for name in _FIELDS:
            v = getattr(self, name)
            if v is not None:
                out[name] = v.to_dict() if isinstance(v, EventTrigger) else v
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Communication:
        """The model a :meth:`to_dict` mapping (or a scenario file's table) describes.

        Raises
        ------
        CommunicationError
            Not a mapping, an unknown key, or a field out of range.

        Examples
        --------
        >>> import tvof_control as tv
        >>> tv.Communication.from_dict({"check_period": 0.01, "trigger": {"c0": 0.5}})
        Communication(check_period=0.01, trigger=EventTrigger(c0=0.5, c1=0.0, alpha=0.0))
        """
        if not isinstance(d, Mapping):
            raise CommunicationError(f"communication must be a mapping, got {d!r}")
        unknown = sorted(set(d) - set(_FIELDS))
        if unknown:
            raise CommunicationError(f"communication: unknown key(s) {unknown}; accepted: "
                                     f"{', '.join(_FIELDS)}")
        kw = dict(d)
        if "trigger" in kw and kw["trigger"] is not None and not isinstance(kw["trigger"],
                                                                             EventTrigger):
            kw["trigger"] = EventTrigger.from_dict(kw["trigger"])
        return cls(**kw)

    def __repr__(self) -> str:
        parts = []
        for name in _FIELDS:
            v = getattr(self, name)
            if v is None:
                continue
            if callable(v) and not isinstance(v, EventTrigger):
                v_s = getattr(v, "__name__", type(v).__name__)
                parts.append(f"{name}=<callable {v_s}>")
            else:
                parts.append(f"{name}={v!r}")
        return f"Communication({', '.join(parts)})"


@dataclass(frozen=True, repr=False)
class PacketCounts:
    """Delivered and lost packets per link of a networked run
    (:attr:`~tvof_control.simulation.Simulation.packets`).

    Attributes
    ----------
    links : tuple of (int, int)
        The links ``(receiver, sender)`` of every topology of the run, 0-based
        (followers ``0..N-1``, leaders ``N..N+M-1``), sorted.
    delivered, lost : ndarray of int, shape (len(links),)
        Packets sent on each link that arrived / were lost (a packet sent but not yet
        usable at the end of the run counts as delivered).

    Examples
    --------
    >>> import numpy as np, tvof_control as tv
    >>> pc = tv.PacketCounts(((0, 1), (1, 0)), np.array([9, 8]), np.array([1, 2]))
    >>> pc.loss_fraction
    0.15
    >>> pc
    PacketCounts(2 links, 17 delivered, 3 lost, loss fraction 0.15)
    """

    links: tuple[tuple[int, int], ...]
    delivered: np.ndarray
    lost: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple((int(i), int(j)) for i, j in self.links))
        object.__setattr__(self, "delivered", np.asarray(self.delivered, dtype=np.int64))
        object.__setattr__(self, "lost", np.asarray(self.lost, dtype=np.int64))
        n = len(self.links)
        if self.delivered.shape != (n,) or self.lost.shape != (n,):
            raise CommunicationError(f"PacketCounts: delivered and lost must have shape "
                                     f"({n},) (one per link), got {self.delivered.shape} "
                                     f"and {self.lost.shape}")

    @property
    def loss_fraction(self) -> float:
        """Lost packets over sent packets, all links together (0.0 when none were sent).

        Examples
        --------
        >>> import numpy as np, tvof_control as tv
        >>> tv.PacketCounts(((0, 1),), np.array([3]), np.array([1])).loss_fraction
        0.25
        """
        sent = int(self.delivered.sum() + self.lost.sum())
        return float(self.lost.sum()) / sent if sent else 0.0

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PacketCounts):
            return NotImplemented
        return (self.links == other.links and np.array_equal(self.delivered, other.delivered)
                and np.array_equal(self.lost, other.lost))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (f"PacketCounts({len(self.links)} links, {int(self.delivered.sum())} delivered, "
                f"{int(self.lost.sum())} lost, loss fraction {self.loss_fraction:.4g})")
