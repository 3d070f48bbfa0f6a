"""Subprocess used by test_dashboard_robustness: bad Foxglove clients plus one healthy one.

    python bad_clients.py WS_URL TOPIC

Opens 2 clients that subscribe to every channel and never read, and 3 that subscribe to
everything and vanish mid-stream (TCP abort, no close frame); then a healthy client subscribes
to TOPIC. Prints "ready", keeps them so until "stop N" arrives on stdin, waits until the
healthy client has sample N, then prints one JSON line {"indices": [...]} with the sample
indices the healthy client received, and exits.
Running in its own process keeps the clients' work out of the test's ROS measurements.
"""
from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import struct
import sys
from pathlib import Path
from urllib.parse import urlparse

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from foxglove_client import FoxgloveClient  # noqa: E402


class StuckClient:
    """A raw WebSocket client that subscribes to channels and then never reads a byte."""

    def __init__(self, url: str, channel_ids: list[int]):
        u = urlparse(url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=10)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f'GET / HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n'
                           f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                           'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n')
                          .encode())
        response = b''
        while b'\r\n\r\n' not in response:
            chunk = self.sock.recv(1)            # the headers only; no frame is ever read
            if not chunk:
                raise ConnectionError('server closed during the handshake')
            response += chunk
        if not response.startswith(b'HTTP/1.1 101'):
            raise ConnectionError(response.decode(errors='replace'))
        self.send_text(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': i + 1, 'channelId': c} for i, c in enumerate(channel_ids)]}))

    def send_text(self, text: str) -> None:
        data = text.encode()
        mask = os.urandom(4)
        header = bytes([0x81]) + (bytes([0x80 | len(data)]) if len(data) < 126
                                  else bytes([0x80 | 126]) + struct.pack('>H', len(data)))
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


async def main(url: str, topic: str) -> None:
    watcher = FoxgloveClient(url)
    await watcher.__aenter__()
    await watcher.wait_for_topics([topic])
    await watcher.wait_until(lambda: len(watcher.channels) >= 5, 20, 'the channels')
    stuck = [StuckClient(url, sorted(watcher.channels)) for _ in range(2)]
    for _ in range(3):
        gone = FoxgloveClient(url)
        await gone.__aenter__()
        await gone.wait_for_topics([topic])
        for t in {c['topic'] for c in gone.channels.values()}:
            await gone.subscribe(t, decode=False)
        await gone.wait_until(lambda: sum(map(len, gone.messages.values())) > 50, 20, 'data')
        gone.ws.transport.abort()
        gone._reader.cancel()
    sub = await watcher.subscribe(topic)
    await watcher.wait_until(lambda: watcher.messages[sub], 30, 'the first message')
    print('ready', flush=True)
    line = await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    last = int(line.split()[1])         # "stop N": report once sample N has arrived
    await watcher.wait_until(lambda: watcher.messages[sub] and watcher.messages[sub][-1].data.sample_index >= last,
                             60, f'sample {last}')
    print(json.dumps({'indices': [m.data.sample_index for m in watcher.messages[sub]],
                      'stuck': len(stuck)}), flush=True)
    await watcher.__aexit__()


if __name__ == '__main__':
    asyncio.run(main(sys.argv[1], sys.argv[2]))
