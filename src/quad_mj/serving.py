"""A viser server's address, checked before anything heavy is imported or any server starts (the
viewer and ``quad_mj.gym``'s ``watch()`` share these).

:func:`check_address` validates ``--host`` and ``--port`` (range, a host that resolves within
a second, an address of this machine, a free port) and says whether the address is loopback
only; the CLI then loads the config and the model, and only then starts the viser server.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import operator
import re
import socket
import threading

from quad_mj.errors import QuadMjError

__all__ = ["check_address", "exposure_warning", "quiet_bad_clients"]

RESOLVE_TIMEOUT_S = 0.8


def _resolve(host: str, prefix: str = "--") -> list[tuple[int, str]]:
    """(family, address) of ``host``, within RESOLVE_TIMEOUT_S (a name server that does not
    answer would otherwise hold the command for 30 s and more)."""
    try:
        ip = ipaddress.ip_address(host)
        return [(socket.AF_INET6 if ip.version == 6 else socket.AF_INET, str(ip))]
    except ValueError:
        pass
    if re.fullmatch(r"[0-9.]+", host):
        raise QuadMjError(f"{prefix}host {host}: not a valid IPv4 address")
    box: dict[str, object] = {}

    def lookup() -> None:
        try:
            box["ok"] = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as e:
            box["err"] = e

    t = threading.Thread(target=lookup, name="quad-mj-resolve", daemon=True)
    t.start()
    t.join(RESOLVE_TIMEOUT_S)
    if "ok" in box:
        return [(fam, str(sa[0])) for fam, _, _, _, sa in box["ok"]]  # type: ignore[attr-defined]
    if "err" in box:
        why = getattr(box["err"], "strerror", None) or box["err"]
        raise QuadMjError(f"{prefix}host {host}: cannot resolve this name ({why})")
    raise QuadMjError(f"{prefix}host {host}: cannot resolve this name (no answer within {RESOLVE_TIMEOUT_S:g} s)")


def check_address(host: str, port: int, prefix: str = "--") -> bool:
    """Check that the viewer can listen at ``host``:``port``; True if it is loopback only.
    ``prefix`` starts the names in the messages (``--`` for the CLI's ``--port``).

    Raises:
      QuadMjError: a port that is not an integer in 0..65535 or is in use, a host that does not
        resolve (within a second) or is not an address of this machine; one line.
    """
    try:
        if isinstance(port, bool):
            raise TypeError
        port = operator.index(port)  # an int, a numpy integer
    except TypeError:
        raise QuadMjError(f"{prefix}port {port!r}: must be an integer in 0..65535 (0: any free port)") from None
    if not 0 <= port <= 65535:
        raise QuadMjError(f"{prefix}port {port}: must be in 0..65535 (0: any free port)")
    if not isinstance(host, str) or not host:
        raise QuadMjError(f"{prefix}host: {'empty' if host == '' else f'expected a host name, got {host!r}'}")
    addrs = _resolve(host, prefix)
    fam, addr = addrs[0]
    s = socket.socket(fam, socket.SOCK_STREAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((addr, int(port)))
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise QuadMjError(f"{prefix}port {port}: already in use on {host}") from None
        if e.errno == errno.EADDRNOTAVAIL:
            raise QuadMjError(f"{prefix}host {host}: {addr} is not an address of this machine") from None
        if e.errno == errno.EACCES:
            raise QuadMjError(f"{prefix}port {port}: permission denied (ports below 1024 need privileges)") from None
        raise QuadMjError(f"{prefix}host {host} {prefix}port {port}: cannot listen there: {e.strerror}") from None
    finally:
        s.close()
    return all(ipaddress.ip_address(a.split("%")[0]).is_loopback for _, a in addrs)


def exposure_warning(host: str, port: int) -> str:
    """The warning printed when the viewer listens beyond loopback."""
    return (f"quad-mj: warning: --host {host}: the viewer has no authentication; anyone who can reach "
            f"port {port} of this machine can watch and control the simulation (an SSH tunnel to "
            "127.0.0.1 is the safe way to view from elsewhere, docs/viewer.md)")


class _OneLinePerBadClient(logging.Filter):
    """websockets logs a traceback when a connection's handler fails (viser's, on a frame it cannot
    decode: random bytes, a text frame, an unknown message); the viewer goes on serving, so one
    line naming the cause is what the terminal needs."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            e = record.exc_info[1]
            why = " ".join(f"{type(e).__name__}: {e}".split()).rstrip(":")[:200]
            record.msg, record.args, record.exc_info, record.exc_text = (
                f"quad-mj viewer: dropped a client that sent what the viewer cannot read ({why})", (), None, None)
        return True


def quiet_bad_clients() -> None:
    """Install :class:`_OneLinePerBadClient` on websockets' server logger (once per process)."""
    log = logging.getLogger("websockets.server")
    if not any(isinstance(f, _OneLinePerBadClient) for f in log.filters):
        log.addFilter(_OneLinePerBadClient())
