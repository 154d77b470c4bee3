"""A scripted OpenAI-compatible chat-completions server on 127.0.0.1 (stdlib ``http.server``), shared by the
interpreter tests (``tests/vlin``) and the reliability tests: scripted replies, HTTP errors, broken bodies, a
slow endpoint. Importable as ``chat_server`` (pytest puts ``tests/`` on the path through its conftest)."""

from __future__ import annotations

import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

__all__ = ["ChatServer", "completion", "closed_port_url"]


def completion(content: str, model: str = "m") -> bytes:
    """A well-formed chat.completion body carrying ``content``."""
    return json.dumps(
        {
            "id": "chatcmpl-test",
            "object": "chat.completion",
            "created": 0,
            "model": model,
            "choices": [
                {"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}
            ],
            "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
        }
    ).encode()


class ChatServer:
    """POST /v1/chat/completions answered from a script, one entry per request (the last one repeats).

    An entry is a reply text (sent as a proper completion), or a tuple ``(status, raw_body_bytes)`` for
    HTTP errors and broken bodies. ``delay_s`` holds every answer back (a slow endpoint); ``drip_s`` sends
    the body one byte every ``drip_s`` seconds (an endpoint that never stalls long enough for a read
    timeout). Each request's JSON body and headers are recorded.
    """

    def __init__(self, script: list, delay_s: float = 0.0, drip_s: float = 0.0) -> None:
        self.script = list(script)
        self.requests: list[dict] = []
        self.headers: list[dict] = []
        self.release = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 (http.server's naming)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                server.requests.append(body)
                server.headers.append({k.lower(): v for k, v in self.headers.items()})
                if delay_s:
                    server.release.wait(delay_s)
                entry = server.script.pop(0) if len(server.script) > 1 else server.script[0]
                status, data = (200, completion(entry)) if isinstance(entry, str) else entry
                if isinstance(data, str):  # a template: echo what the client sent (a careless server)
                    data = data.replace("{auth}", self.headers.get("Authorization", "")).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    if drip_s:
                        for i in range(len(data)):
                            if server.release.wait(drip_s):
                                return
                            self.wfile.write(data[i : i + 1])
                            self.wfile.flush()
                    else:
                        self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client gave up (timeout tests)

            def log_message(self, *args):  # keep test output clean
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def __enter__(self) -> ChatServer:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.release.set()
        self.httpd.shutdown()
        self.httpd.server_close()


def closed_port_url() -> str:
    """The URL of a port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"
