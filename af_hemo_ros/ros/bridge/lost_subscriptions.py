"""Client subscriptions that foxglove-sdk drops in its advertise race, read from its log.

foxglove-sdk 0.30.3 announces a channel added while a client is connected by queueing the
``advertise`` message to that client *first* and recording that the client knows the channel
*afterwards* (``ConnectedClient::advertise_channels``). A client that answers the advertisement
at once with ``subscribe`` can be served in between: the SDK then refuses the subscription
("Unknown channel ID: N" status), keeps nothing of it and logs, at ERROR on
``foxglove.websocket.connected_client``, ``Client ADDR attempted to subscribe to unknown
channel: N``. The client believes it is subscribed and never gets data. Channels present when a
client connects are not affected (the SDK advertises them before it reads from the client).

:class:`LostSubscriptionWatch` collects the channel ids of those log records; the bridge
re-advertises such a channel (see ``FoxgloveBridge._readvertise``), and clients subscribe again.
"""
from __future__ import annotations

import collections
import logging
import re

SDK_LOGGER = 'foxglove.websocket.connected_client'
_UNKNOWN_CHANNEL = re.compile(r'attempted to subscribe to unknown channel: (\d+)\s*$')


class LostSubscriptionWatch(logging.Filter):
    """A filter on the SDK's client logger that remembers refused channel ids and lets every
    record through (a filter, not a handler, so the SDK's log output stays as it was).

    ``filter`` runs on an SDK thread that holds the client's channel lock and the GIL: it only
    appends to a deque (atomic in CPython) and must never call into the SDK or take the
    bridge's lock (that could deadlock against a channel being added on the executor thread).
    """

    def __init__(self):
        super().__init__()
        self._ids: collections.deque[int] = collections.deque()
        self._logger = logging.getLogger(SDK_LOGGER)

    def install(self) -> None:
        self._logger.addFilter(self)

    def remove(self) -> None:
        self._logger.removeFilter(self)

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            match = _UNKNOWN_CHANNEL.search(record.getMessage())
        except Exception:       # noqa: BLE001 - a malformed record is not ours to report
            match = None
        if match:
            self._ids.append(int(match.group(1)))
        return True

    def take(self) -> set[int]:
        """The channel ids refused since the last call."""
        out = set()
        while self._ids:
            out.add(self._ids.popleft())
        return out
