"""Listening addresses of the dashboards (Foxglove server, monitor page): checks and URLs.

Both bind to loopback unless the user names another address (``--host 0.0.0.0``): that choice
is explicit, and the servers then say on stderr that they are reachable from the network.
"""
from __future__ import annotations

import ipaddress
import socket
import sys

from af_hemo_ros.errors import CliError

DEFAULT_HOST = '127.0.0.1'


def is_loopback(host: str) -> bool:
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind_address(host: str, port: int, what: str = 'port', warn: bool = True) -> None:
    """CliError for a port outside 0..65535 or a host name that does not resolve; a warning on
    stderr (``warn``) when the address is not loopback."""
    if not 0 <= port <= 65535:
        raise CliError(f'--{what} must be in [0, 65535], got {port}')
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise CliError(f'--host {host!r} is not a usable address: {exc.strerror}') from None
    if warn and not is_loopback(host):
        print(f'warning: listening on {host}: anyone who can reach this machine can watch and '
              'steer the patients (no authentication)', file=sys.stderr)


def _url_host(host: str) -> str:
    if host in ('0.0.0.0', '::', ''):
        return '127.0.0.1'          # where to point a local browser
    return f'[{host}]' if ':' in host else host


def ws_url(host: str, port: int) -> str:
    return f'ws://{_url_host(host)}:{port}'


def http_url(host: str, port: int) -> str:
    return f'http://{_url_host(host)}:{port}'
