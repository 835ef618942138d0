"""A server on a loopback port, served on a thread of its own: the lifecycle the emulator's camera (HTTP),
control API (HTTP) and SCPI supply (TCP) share. Made bound (its port known at once, 0: any free one), started
with :meth:`LoopbackServer.start`, stopped and unbound by :meth:`LoopbackServer.close` (started or not)."""

from __future__ import annotations

import socketserver
import threading


class LoopbackServer:
    def __init__(self, server_class: type[socketserver.TCPServer], handler: type[socketserver.BaseRequestHandler],
                 name: str, port: int = 0) -> None:
        class Server(server_class):  # type: ignore[valid-type, misc]
            daemon_threads = True       # a connection's thread never holds the process open
            allow_reuse_address = True

        self._server = Server(("127.0.0.1", port), handler)
        self.port: int = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, name=name, daemon=True)

    def start(self) -> "LoopbackServer":
        self._thread.start()
        return self

    def close(self) -> None:
        if self._thread.is_alive():          # shutdown() waits for serve_forever, which never started
            self._server.shutdown()
        self._server.server_close()
