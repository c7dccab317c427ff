"""Where prediction jobs run: the ``workers`` count and the Dask ``scheduler`` address, checked
before any job starts.

``workers`` is a positive integer (``None``: one per CPU core); ``0``, negative counts,
fractions, booleans and strings are refused by name, never silently run in this process.

A scheduler address is what ``distributed.Client`` accepts: ``PROTOCOL://HOST:PORT`` with
``PROTOCOL`` one of :data:`SCHEDULER_PROTOCOLS` (``tcp://10.0.0.5:8786``), or ``HOST:PORT``
(taken as ``tcp``). :func:`check_scheduler` refuses any other text in one line that names
the option, and (``connect=True``) a ``tcp`` address where nothing accepts a connection,
within ``timeout`` seconds, so that a typo fails before minutes of work, not after them.
"""

from __future__ import annotations

import re
import socket

from egocp.geometry.validation import check_int

__all__ = ["SCHEDULER_PROTOCOLS", "SchedulerError", "check_workers", "check_scheduler"]

#: Address protocols of ``distributed`` (``inproc`` only reaches a scheduler in this process).
SCHEDULER_PROTOCOLS = ("tcp", "tls", "ucx", "ws", "wss", "inproc")

class SchedulerError(RuntimeError):
    """The Dask scheduler could not be reached or failed during a run (the message names its
    address and the cause)."""


_ADDRESS = re.compile(r"^(?:(?P<proto>[a-z]+)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.\-]+):(?P<port>\d{1,5})/?$")


def check_workers(workers, name: str = "workers") -> int | None:
    """``workers`` as an ``int`` >= 1, or ``None`` (one per core).

    Parameters
    ----------
    workers : int or None
        Local prediction processes; 1 runs the jobs in this process.
    name : str
        The argument's name in the message (``--workers`` for the command line).

    Raises
    ------
    ValueError
        For 0, a negative count or anything that is not an integer, naming ``name``.
    """
    if workers is None:
        return None
    try:
        n = check_int(workers, name)
    except ValueError:
        raise ValueError(f"{name}: must be a whole number of processes >= 1 (or left out: one per CPU core), "
                         f"got {workers!r}") from None
    if n < 1:
        raise ValueError(f"{name}: must be >= 1 (1 runs in this process; leave it out for one per CPU core), "
                         f"got {n}")
    return n


def check_scheduler(address, name: str = "scheduler", connect: bool = False, timeout: float = 5.0) -> str | None:
    """A Dask scheduler address, checked; ``None`` stays ``None`` (local processes).

    Parameters
    ----------
    address : str or None
        ``PROTOCOL://HOST:PORT`` or ``HOST:PORT``.
    name : str
        The argument's name in the messages (``--scheduler`` for the command line).
    connect : bool
        Also open (and close) a TCP connection to a ``tcp``, ``tls``, ``ws`` or ``wss``
        address, and refuse ``inproc`` (only reachable inside the process that made it).
    timeout : float
        Seconds the connection may take.

    Returns
    -------
    str or None
        The address as given (stripped).

    Raises
    ------
    ValueError
        An address of another form, a port outside 1-65535, an unknown protocol, or (with
        ``connect``) an address whose port refuses or does not answer, or an ``inproc`` one; the message names
        ``name``, the address and the cause.
    """
    if address is None:
        return None
    if not isinstance(address, str):
        raise ValueError(f"{name}: expected an address such as tcp://HOST:8786, got {type(address).__name__}")
    text = address.strip()
    m = _ADDRESS.match(text)
    if m is None:
        raise ValueError(f"{name} {address!r}: not a Dask scheduler address (expected PROTOCOL://HOST:PORT such as "
                         f"tcp://10.0.0.5:8786, or HOST:PORT)")
    proto = m.group("proto") or "tcp"
    if proto not in SCHEDULER_PROTOCOLS:
        raise ValueError(f"{name} {address!r}: unknown protocol {proto!r} (expected one of "
                         f"{', '.join(SCHEDULER_PROTOCOLS)})")
    port = int(m.group("port"))
    if not 1 <= port <= 65535:
        raise ValueError(f"{name} {address!r}: port {port} outside 1-65535")
    if connect and proto == "inproc":
        raise ValueError(f"{name} {address!r}: an inproc scheduler lives inside one Python process, so a new "
                         "command cannot reach it; give the tcp:// address of a running scheduler")
    if connect and proto in ("tcp", "tls", "ws", "wss"):   # all four run over TCP: the port must answer
        host = m.group("host").strip("[]")
        try:
            with socket.create_connection((host, port), timeout=timeout):
                pass
        except OSError as exc:
            raise ValueError(f"{name} {address!r}: no scheduler answers there ({exc or type(exc).__name__})") from None
    return text
