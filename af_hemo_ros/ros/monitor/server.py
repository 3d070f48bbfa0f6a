"""``af-hemo monitor``: serve the bedside-monitor page (static files, no build step, no CDN).

The page (``static/``) is plain HTML/CSS/ES modules; it connects to the Foxglove server named
in ``/config.json`` (``--bridge-url``, or ``ws://<the page's host>:--bridge-port``) and decodes
CDR itself. Only the shipped files are served, read-only; everything else is 404.
Prints ``af-hemo monitor: bedside monitor on http://HOST:PORT`` once it listens.
"""
from __future__ import annotations

import argparse
import json
import signal
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros.web_address import DEFAULT_HOST, check_bind_address, http_url

DEFAULT_PORT = 8080
DEFAULT_BRIDGE_PORT = 8765
READY_PREFIX = 'af-hemo monitor: bedside monitor on '
CONTENT_TYPES = {'.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8',
                 '.css': 'text/css; charset=utf-8', '.png': 'image/png', '.svg': 'image/svg+xml'}
# The page loads nothing from elsewhere; it only opens WebSockets (to the Foxglove server).
CSP = "default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' data:"


def static_files() -> dict[str, tuple[bytes, str]]:
    """``/name`` -> (content, content type) for every shipped file of the page."""
    root = resources.files('af_hemo_ros.ros.monitor') / 'static'
    out = {}
    for entry in root.iterdir():
        suffix = '.' + entry.name.rsplit('.', 1)[-1]
        if entry.is_file() and suffix in CONTENT_TYPES:
            out['/' + entry.name] = (entry.read_bytes(), CONTENT_TYPES[suffix])
    out['/'] = out['/index.html']
    return out


def make_handler(files: dict, config: dict):
    config_bytes = json.dumps(config).encode()

    class Handler(BaseHTTPRequestHandler):
        server_version = 'af-hemo-monitor'

        def do_GET(self):           # noqa: N802 (http.server naming)
            self._answer(send_body=True)

        def do_HEAD(self):          # noqa: N802
            self._answer(send_body=False)

        def _answer(self, send_body: bool):
            path = self.path.split('?', 1)[0]
            if path == '/config.json':
                body, ctype = config_bytes, 'application/json'
            elif path in files:
                body, ctype = files[path]
            else:
                self.send_error(HTTPStatus.NOT_FOUND)
                return
            self.send_response(HTTPStatus.OK)
            self.send_header('Content-Type', ctype)
            self.send_header('Content-Length', str(len(body)))
            self.send_header('Cache-Control', 'no-cache')
            self.send_header('X-Content-Type-Options', 'nosniff')
            self.send_header('Content-Security-Policy', CSP)
            self.end_headers()
            if send_body:
                self.wfile.write(body)

        def log_message(self, format, *args):     # noqa: A002 - quiet: one line per request is noise
            pass

    return Handler


def start(host: str, port: int, bridge_url: str | None, bridge_port: int) -> ThreadingHTTPServer:
    """A running server (serving on a daemon thread); ``.shutdown()`` stops it."""
    config = {'bridge_url': bridge_url, 'bridge_port': bridge_port}
    try:
        httpd = ThreadingHTTPServer((host, port), make_handler(static_files(), config))
    except OSError as exc:
        raise CliError(f'cannot listen on {host}:{port}: {exc.strerror}') from None
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, name='monitor-http', daemon=True).start()
    return httpd


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--host', default=DEFAULT_HOST,
                        help=f'address to listen on (default {DEFAULT_HOST}; anything else exposes '
                             'the page to the network)')
    parser.add_argument('--port', type=int, default=DEFAULT_PORT,
                        help=f'TCP port (default {DEFAULT_PORT}; 0 = any free port)')
    parser.add_argument('--bridge-url', default=None,
                        help='WebSocket URL of the Foxglove server (default: ws://<host the page '
                             'was loaded from>:--bridge-port)')
    parser.add_argument('--bridge-port', type=int, default=DEFAULT_BRIDGE_PORT,
                        help=f'port of the Foxglove server (default {DEFAULT_BRIDGE_PORT})')


def run(args: argparse.Namespace) -> int:
    check_bind_address(args.host, args.port)
    if not 1 <= args.bridge_port <= 65535:
        raise CliError(f'--bridge-port must be in [1, 65535], got {args.bridge_port}')
    if args.bridge_url is not None and not args.bridge_url.startswith(('ws://', 'wss://')):
        raise CliError(f'--bridge-url must start with ws:// or wss://, got {args.bridge_url!r}')
    httpd = start(args.host, args.port, args.bridge_url, args.bridge_port)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(READY_PREFIX + http_url(args.host, httpd.server_address[1]), flush=True)
        stop.wait()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        httpd.shutdown()
        httpd.server_close()
    return 0
