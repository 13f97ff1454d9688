"""Who may command the served arm: one client at a time holds the lease; the others observe.

Pure bookkeeping; time [s] is an argument. A client is "seen" whenever a heartbeat, goal or
control request of it arrives. The holder loses the lease when it has been silent for longer
than ``deadline_s`` (the server then holds the pose) or when it releases it.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Lease:
    """``deadline_s`` [s]: silence after which the holder loses the lease."""

    deadline_s: float
    holder: str = ""
    _seen: dict[str, float] = field(default_factory=dict)

    #: Clients remembered at most (the oldest are forgotten: a flood of ids cannot grow it).
    MAX_CLIENTS = 256

    def seen(self, client: str, now: float) -> None:
        """``client`` is alive at ``now`` [s]."""
        if client not in self._seen and len(self._seen) >= self.MAX_CLIENTS:
            oldest = min((c for c in self._seen if c != self.holder), key=self._seen.__getitem__,
                         default=None)
            if oldest is not None:
                del self._seen[oldest]
        self._seen[client] = now

    def silent_for(self, client: str, now: float) -> float:
        """How long ``client`` has been silent [s] (infinite if never seen)."""
        t = self._seen.get(client)
        return float("inf") if t is None else now - t

    def acquire(self, client: str, now: float) -> bool:
        """Take the lease if it is free, ours, or its holder is past the deadline."""
        self.seen(client, now)
        if self.holder in ("", client) or self.silent_for(self.holder, now) > self.deadline_s:
            self.holder = client
            return True
        return False

    def holds(self, client: str) -> bool:
        """Whether ``client`` holds the lease now."""
        return bool(self.holder) and self.holder == client

    def release(self, client: str) -> bool:
        """Give the lease up (only its holder can); True if it was held by ``client``."""
        if self.holds(client):
            self.holder = ""
            return True
        return False

    def expire(self, now: float) -> str:
        """Drop a holder silent for longer than the deadline; returns its id, or ""."""
        if self.holder and self.silent_for(self.holder, now) > self.deadline_s:
            gone, self.holder = self.holder, ""
            return gone
        return ""
