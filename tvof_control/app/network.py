"""What a run says about its links: the communication model of the simulation (sampled or
event-triggered sending, loss, quantization), its packet counts, and what the delay
certificates beside it do not cover.

The LMI certificates of the package assume continuous links: every value is carried with
only its delay tau(t), 0 <= tau(t) <= sigma, |tau'(t)| <= delta < 1. A sampled link holds
each value until the next packet arrives, so the age t - s(t) of the value it carries
lies in [0, sigma + T] and grows with rate 1 between arrivals; the rate bound delta < 1
excludes it. Every summary that shows a certificate next to a networked simulation says so
(:func:`certificate_scope`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["certificate_scope", "describe_communication"]


def describe_communication(comm: Any) -> str:
    """One sentence on a :class:`~tvof_control.simulation.Communication`.

    Parameters
    ----------
    comm : Communication or None

    Returns
    -------
    str

    Examples
    --------
    >>> import tvof_control as tv
    >>> print(describe_communication(tv.Communication(period=0.1, loss=0.2, seed=3)))
    sampled links: every agent sends every T = 0.1 s; packets lost with probability 0.2
    (Bernoulli per receiver, sender and packet, seed 3)
    >>> describe_communication(None)
    'continuous links (every value carried with only its delay)'
    """
    if comm is None:
        return "continuous links (every value carried with only its delay)"
    if comm.event_triggered:
        tr = comm.trigger
        parts = [f"event-triggered links: every agent checks every h = {comm.check_period:g} s "
                 f"and sends when its value moved by >= {tr.c0:g} + {tr.c1:g} "
                 f"exp(-{tr.alpha:g} t) since its last send"]
    else:
        parts = [f"sampled links: every agent sends every T = {comm.period:g} s"]
    if callable(comm.loss):
        name = getattr(comm.loss, "__name__", type(comm.loss).__name__)
        parts.append(f"packets lost as the callable {name}(receiver, sender, m) says")
    elif comm.loss:
        parts.append(f"packets lost with probability {comm.loss:g} (Bernoulli per receiver, "
                     f"sender and packet, seed {comm.seed})")
    if comm.quantization is not None:
        parts.append(f"sent values quantized with step {comm.quantization:g}")
    return "; ".join(parts)


def certificate_scope(comm: Any) -> str | None:
    """What the delay certificates do not cover in a networked simulation (None for
    continuous links).

    Parameters
    ----------
    comm : Communication or None

    Returns
    -------
    str or None

    Examples
    --------
    >>> import tvof_control as tv
    >>> certificate_scope(None) is None
    True
    >>> certificate_scope(tv.Communication(period=0.1))[:60]
    'the delay certificates of this package assume continuous lin'
    """
    if comm is None:
        return None
    if comm.event_triggered:
        hold = (f"at least h = {comm.check_period:g} s and, between sends, as long as the "
                "trigger waits")
    else:
        hold = f"up to sigma + T = sigma + {comm.period:g} s"
    lost = ("; a lost packet lengthens the hold to the next delivered one"
            if comm.loss is not None and (callable(comm.loss) or comm.loss > 0) else "")
    quant = ("; quantization adds a bounded error the certificates do not model"
             if comm.quantization is not None else "")
    return ("the delay certificates of this package assume continuous links (each value "
            "carried with only its delay, 0 <= tau(t) <= sigma, |tau'(t)| <= delta < 1). A "
            "networked link holds each packet until the next one arrives: the age of the value "
            f"it carries is {hold} and grows with rate 1 between arrivals, which delta < 1 "
            f"excludes{lost}{quant}. The certificate does not cover this simulation; the "
            "simulation shows what these links do")


def _sim_network(sim: Any) -> dict[str, Any] | None:
    if sim is None or getattr(sim, "communication", None) is None:
        return None
    sends = np.asarray(sim.sends)
    t_end = float(sim.t[-1])
    out: dict[str, Any] = {"sends": [int(s) for s in sends],
                           "sends_total": int(sends.sum()),
                           "sends_per_second": (float(sends.sum()) / (sends.size * t_end)
                                                if t_end > 0 else None)}
    pc = getattr(sim, "packets", None)
    if pc is not None:
        out["packets"] = {"links": [list(lk) for lk in pc.links],
                          "delivered": [int(v) for v in pc.delivered],
                          "lost": [int(v) for v in pc.lost],
                          "delivered_total": int(pc.delivered.sum()),
                          "lost_total": int(pc.lost.sum()),
                          "loss_fraction": float(pc.loss_fraction)}
    comm = sim.communication
    if not comm.event_triggered and t_end > 0:
        out["sends_sampled"] = int(np.floor(t_end / comm.period * (1 + 1e-12))) + 1
    elif t_end > 0:
        out["sends_at_every_check"] = int(np.floor(t_end / comm.check_period * (1 + 1e-12))) + 1
    return out


def communication_json(scenario: Any, sim: Any, certified: bool) -> dict[str, Any] | None:
    """The ``communication`` section of ``summary.json`` (None for continuous links).

    Parameters
    ----------
    scenario : Scenario
    sim : Simulation or None
    certified : bool
        Whether a certificate is shown beside the simulation (then the scope note is set).
    """
    comm = getattr(scenario, "communication", None)
    if comm is None:
        return None
    try:
        model: Any = comm.to_dict()
    except Exception:  # noqa: BLE001 - a callable loss cannot be written; describe it
        model = {"description": describe_communication(comm)}
    return {"model": model, "description": describe_communication(comm),
            "simulation": _sim_network(sim),
            "certificate_scope": certificate_scope(comm) if certified else None}


def communication_lines(scenario: Any, sim: Any, certified: bool, wrap: Any,
                        names: Any = None) -> list[str]:
    """The ``Links:`` section of the text summary ([] for continuous links).

    ``wrap(text, indent, more)`` is the summary's line wrapper; ``names`` the agents'
    names, followers then leaders (default ``agent 0``, ``agent 1``, ...).
    """
    comm = getattr(scenario, "communication", None)
    if comm is None:
        return []
    lines = wrap(f"Links: {describe_communication(comm)}.", "", "  ")
    net = _sim_network(sim)
    if net is not None:
        per = f"{net['sends_per_second']:.4g}" if net["sends_per_second"] is not None else "-"
        ref = ""
        if "sends_at_every_check" in net:
            full = len(net["sends"]) * net["sends_at_every_check"]
            ref = (f" (sending at every check: {net['sends_at_every_check']} per agent; "
                   f"{1 - net['sends_total'] / full:.1%} saved)")
        who = list(names) if names is not None else [f"agent {j}" for j in
                                                     range(len(net["sends"]))]
        counts = ", ".join(f"{w} {s}" for w, s in zip(who, net["sends"], strict=True))
        lines += wrap(f"sends: {counts}; {per} per agent and second{ref}")
        pk = net.get("packets")
        if pk is not None:
            lines += wrap(f"packets on {len(pk['links'])} links: {pk['delivered_total']} "
                          f"delivered, {pk['lost_total']} lost (loss fraction "
                          f"{pk['loss_fraction']:.4g})")
    if certified:
        lines += wrap(f"note: {certificate_scope(comm)}.")
    return lines
