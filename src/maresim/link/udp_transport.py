"""A UDP endpoint for a protocol's codec: one socket bound to a host and port (127.0.0.1 unless told otherwise; port
0: one the OS chooses), datagrams received with a timeout and at most a bounded number at a time, and sent to the
addresses the clients' datagrams come from and to static peers (docs/sil.md, "IMC over UDP").

It never raises for what the network does: a send that fails (a peer's port closed, a full buffer) is counted in
``send_errors``; only binding the socket (a port in use, a host not of this machine) is an InputError.
"""

from __future__ import annotations

import errno
import select
import socket

from ..errors import InputError, describe_value

#: The largest datagram read (UDP's largest payload; an IMC packet is at most 65,535 bytes).
MAX_DATAGRAM = 65535
#: The port numbers a peer or a listening port may have (0 for a listening port: the OS chooses).
PORT_RANGE = (1, 65535)


def parse_peer(text: str) -> tuple[str, int]:
    """``HOST:PORT`` as (host, port), or an InputError naming the value and the form expected."""
    if isinstance(text, str) and ":" in text:
        host, _, port = text.rpartition(":")
        if host and port.isdigit() and PORT_RANGE[0] <= int(port) <= PORT_RANGE[1]:
            return host, int(port)
    raise InputError([f"peer = {describe_value(text)}: must be HOST:PORT with a port in [{PORT_RANGE[0]}, "
                      f"{PORT_RANGE[1]}] (e.g. 127.0.0.1:6002)"], source="--peer")


def checked_port(port) -> int:
    """A listening port: a whole number in [0, 65535] (0: the OS chooses a free one)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= PORT_RANGE[1]:
        raise InputError([f"port = {describe_value(port)}: must be a whole number in [0, {PORT_RANGE[1]}] (0: one "
                          f"the OS chooses)"], source="--port")
    return port


class UdpEndpoint:
    """A UDP socket bound to (``host``, ``port``); ``address`` is where it listens (the port the OS chose for 0)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        port = checked_port(port)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((host, port))
        except (OSError, OverflowError) as exc:
            self._socket.close()
            reason = "in use" if getattr(exc, "errno", None) == errno.EADDRINUSE else str(exc)
            raise InputError([f"{host}:{port}: cannot listen there ({reason})"], source="--port") from None
        self._socket.setblocking(False)
        self.address: tuple[str, int] = self._socket.getsockname()[:2]
        self.send_errors = 0
        self.sent = 0

    def receive(self, timeout: float, limit: int) -> list[tuple[bytes, tuple[str, int]]]:
        """The datagrams waiting (at most ``limit``), waiting up to ``timeout`` s for the first."""
        sock = self._socket
        if timeout > 0.0:
            ready, _, _ = select.select((sock,), (), (), timeout)
            if not ready:
                return []
        received = []
        receive = sock.recvfrom
        for _ in range(limit):
            try:
                data, source = receive(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # an ICMP error of an earlier send reported here (Linux): nothing to read
                self.send_errors += 1
                continue
            received.append((data, source[:2]))
        return received

    def send(self, data: bytes, destinations) -> None:
        """``data`` to each of ``destinations`` ((host, port) pairs); a failure is counted, never raised."""
        send = self._socket.sendto
        for destination in destinations:
            try:
                send(data, destination)
                self.sent += 1
            except OSError:
                self.send_errors += 1

    def close(self) -> None:
        self._socket.close()

    def __enter__(self) -> UdpEndpoint:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
