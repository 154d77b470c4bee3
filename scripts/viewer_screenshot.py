"""Open a recording in Rerun's web viewer in headless Chromium and save a screenshot of what it shows.

    python scripts/viewer_screenshot.py runs/find_mouse.rrd --out docs/viewer.png [--size 1600x1000]
        [--wait 180] [--when tick@250]

It starts ``rerun --serve-web --bind 127.0.0.1`` on the file, opens the viewer page in Chromium
(``--headless=new``, software WebGL through SwiftShader) and drives it over the DevTools protocol:
the screenshot is taken once two screenshots ``--settle`` seconds apart are alike (the recording has
loaded, playback ended and the layout stopped moving) or after ``--wait`` seconds. ``--when`` asks the
viewer to open at that time instead (a ``#when=`` fragment on the data source's URL). Needs the ``rerun`` CLI and a
``chromium`` binary (Debian package ``chromium``); nothing here is a dependency of vlinbt. Everything
listens on 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path


class DevTools:
    """The smallest WebSocket client that speaks Chromium's DevTools protocol (text frames, JSON)."""

    def __init__(self, ws_url: str) -> None:
        rest = ws_url.removeprefix("ws://")
        host_port, _, path = rest.partition("/")
        host, _, port = host_port.partition(":")
        self.sock = socket.create_connection((host, int(port)), timeout=60)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET /{path} HTTP/1.1\r\nHost: {host_port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError(f"DevTools refused the WebSocket: {head[:200]!r}")
        self.next_id = 0

    def _send(self, text: str) -> None:
        data = text.encode()
        mask = os.urandom(4)
        n = len(data)
        header = bytes([0x81])
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def _exact(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            part = self.sock.recv(n - len(buf))
            if not part:
                raise ConnectionError("DevTools closed the connection")
            buf += part
        return buf

    def _recv(self) -> str:
        message = b""
        while True:
            b0, b1 = self._exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._exact(8))[0]
            payload = self._exact(n)
            if b0 & 0x0F == 0x9:  # ping
                continue
            message += payload
            if b0 & 0x80:
                return message.decode()

    def call(self, method: str, **params: object) -> dict:
        """Send one command and return its result (events that arrive meanwhile are dropped)."""
        self.next_id += 1
        self._send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self._recv())
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout_s: float) -> bytes:
    end = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                return r.read()
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.5)


def _rerun_cli() -> str:
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def screenshot(
    rrd: Path, out: Path, size: tuple[int, int], wait_s: float, settle_s: float, when: str | None
) -> float:
    """Open ``rrd`` in the web viewer, save a PNG of the page to ``out``; return the seconds it took."""
    web, grpc, cdp = _free_port(), _free_port(), _free_port()
    procs: list[subprocess.Popen] = []
    t0 = time.monotonic()
    try:
        procs.append(
            subprocess.Popen(
                [
                    _rerun_cli(),
                    "--serve-web",
                    "--bind",
                    "127.0.0.1",
                    "--web-viewer-port",
                    str(web),
                    "--port",
                    str(grpc),
                    str(rrd),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )
        _wait_http(f"http://127.0.0.1:{web}/", 60)
        profile = tempfile.mkdtemp(prefix="vlinbt-chromium-")
        procs.append(
            subprocess.Popen(
                [
                    shutil.which("chromium") or "chromium",
                    "--headless=new",
                    "--no-sandbox",
                    "--use-angle=swiftshader",
                    "--enable-unsafe-swiftshader",
                    "--ignore-gpu-blocklist",
                    f"--remote-debugging-port={cdp}",
                    "--remote-debugging-address=127.0.0.1",
                    f"--user-data-dir={profile}",
                    f"--window-size={size[0]},{size[1]}",
                    "about:blank",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )
        pages = json.loads(_wait_http(f"http://127.0.0.1:{cdp}/json/list", 60))
        page = next(p for p in pages if p.get("type") == "page")
        tools = DevTools(page["webSocketDebuggerUrl"])
        tools.call(
            "Emulation.setDeviceMetricsOverride",
            width=size[0],
            height=size[1],
            deviceScaleFactor=1,
            mobile=False,
        )
        source = f"rerun+http://127.0.0.1:{grpc}/proxy"
        if when is not None:
            source += f"#when={when}"
        url = f"http://127.0.0.1:{web}/?url={urllib.parse.quote(source, safe='')}"
        tools.call("Page.navigate", url=url)
        end = time.monotonic() + wait_s
        last = b""
        while True:
            time.sleep(settle_s)
            png = base64.b64decode(tools.call("Page.captureScreenshot", format="png")["data"])
            digest = hashlib.sha1(png).digest()
            if digest == last or time.monotonic() > end:
                break
            last = digest
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(png)
        return time.monotonic() - t0
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(p.pid, signal.SIGKILL)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("--out", type=Path, default=Path("viewer.png"))
    ap.add_argument("--size", default="1600x1000", help="viewport in CSS pixels, WxH")
    ap.add_argument("--wait", type=float, default=180.0, help="most seconds to wait for the page to settle")
    ap.add_argument("--settle", type=float, default=10.0, help="seconds between two screenshots compared")
    ap.add_argument("--when", default=None, help="where to put the time cursor, TIMELINE@VALUE (tick@250)")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    took = screenshot(args.rrd, args.out, (w, h), args.wait, args.settle, args.when)
    print(f"{args.out}: {args.out.stat().st_size / 1024:.0f} KB after {took:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
