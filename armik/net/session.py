"""Zenoh session configuration for ``armik serve`` and its clients, and the exposure check.

Sessions are peers with explicit endpoints and no scouting (multicast and gossip off): a
server listens where it is told (``tcp/127.0.0.1:7447`` by default) and a client connects to
one endpoint and listens nowhere. Listening beyond the loopback interface is refused unless the
Zenoh configuration file gives TLS (a listen certificate and key, on a ``tls/`` or ``quic/``
endpoint) or user/password authentication, or ``--insecure`` says so explicitly.
"""

from __future__ import annotations

import ipaddress
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armik.errors import BusError, ConfigError

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
_PROTOCOLS = ("tcp", "tls", "quic", "udp", "ws", "unixsock-stream")


@dataclass(frozen=True)
class Endpoint:
    """A Zenoh locator ``proto/host:port`` split up; ``loopback``: only this machine can
    reach it."""

    text: str
    proto: str
    host: str
    port: int

    @property
    def loopback(self) -> bool:
        """True when only this machine can connect (127.0.0.0/8, ::1, localhost)."""
        if self.proto == "unixsock-stream":
            return True
        host = self.host.strip("[]")
        if host == "localhost":
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            return False  # a name: it may resolve anywhere


def parse_endpoint(text: str, option: str) -> Endpoint:
    """Parse ``tcp/127.0.0.1:7447`` (IPv6 as ``tcp/[::1]:7447``); ConfigError naming
    ``option`` if malformed. Anything after ``#`` or ``?`` (Zenoh's endpoint metadata) is
    kept in ``text`` but not parsed."""
    proto, sep, rest = text.partition("/")
    addr = rest.split("#", 1)[0].split("?", 1)[0]
    if proto == "unixsock-stream" and sep and addr:
        return Endpoint(text, proto, addr, 0)
    host, colon, port = addr.rpartition(":")
    if not sep or proto not in _PROTOCOLS or not colon or not host or not port.isdigit() \
            or not 0 <= int(port) <= 65535:
        raise ConfigError(f"bad endpoint {text!r}", field=option,
                          hint="write PROTO/HOST:PORT, e.g. tcp/127.0.0.1:7447 or "
                          "tls/192.168.1.20:7447")
    return Endpoint(text, proto, host, int(port))


def load_config(path: Path | None) -> Any:
    """The Zenoh configuration in ``path`` (JSON5), or an empty one; ConfigError with the
    file's name if Zenoh refuses it."""
    import zenoh

    if path is None:
        return zenoh.Config()
    if not Path(path).is_file():
        raise ConfigError("no such file", path=path, field="--config",
                          hint="give a Zenoh JSON5 configuration (docs/network.md has one)")
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as err:  # zenoh raises ZError with a multi-line text
        raise ConfigError(f"Zenoh refused the configuration: {_first(err)}", path=path,
                          field="--config",
                          hint="see docs/network.md for a working example") from None


def _first(err: Exception) -> str:
    """Zenoh's error text cut to its first clause (it may append the whole configuration as
    JSON and a Rust source location)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    for cut in (": {", " at /", " at "):
        text = text.split(cut, 1)[0]
    return text[:200]


def _get(config: Any, key: str) -> Any:
    try:
        return json.loads(config.get_json(key))
    except Exception:  # a key the config does not have
        return None


def protection(config: Any) -> str | None:
    """What protects a session with ``config`` beyond the loopback: "TLS", "user/password",
    or None."""
    user = _get(config, "transport/auth/usrpwd/user")
    password = _get(config, "transport/auth/usrpwd/password")
    dictionary = _get(config, "transport/auth/usrpwd/dictionary_file")
    if user and (password or dictionary):
        return "user/password"
    cert = _get(config, "transport/link/tls/listen_certificate")
    key = _get(config, "transport/link/tls/listen_private_key")
    if cert and key:
        return "TLS"
    return None


def check_exposure(endpoints: list[Endpoint], config: Any, *, insecure: bool,
                   config_path: Path | None) -> str | None:
    """Refuse (ConfigError, one line) to listen beyond the loopback without user/password
    authentication, TLS (a certificate and key, every exposed endpoint ``tls/`` or ``quic/``)
    or ``insecure``. Returns a warning line when ``insecure`` lets it through, else None."""
    exposed = [e for e in endpoints if not e.loopback]
    if not exposed:
        return None
    how = protection(config)
    if how == "user/password":
        return None
    plain = [e.text for e in exposed if e.proto not in ("tls", "quic")]
    if how == "TLS" and not plain:
        return None
    names = ", ".join(plain if how == "TLS" else [e.text for e in exposed])
    if insecure:
        return (f"armik serve: listening on {names} WITHOUT TLS or authentication "
                "(--insecure): anyone on the network can see and command the arm")
    where = f" in {config_path}" if config_path is not None else ""
    if how == "TLS":
        raise ConfigError(f"{names} is not encrypted although the configuration{where} has a "
                          "TLS certificate", field="--listen",
                          hint="listen on tls/HOST:PORT, or pass --insecure")
    raise ConfigError(
        f"refusing to listen on {names} beyond this machine without TLS or user/password "
        f"authentication{where}", field="--listen",
        hint="give --config with transport/link/tls or transport/auth/usrpwd (docs/network.md), "
        "listen on tcp/127.0.0.1, or pass --insecure")


def peer_config(config: Any, *, listen: list[str], connect: list[str]) -> Any:
    """``config`` made into armik's peer: the given endpoints only, no scouting."""
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    # the ROS bridge's transient-local cache (an advanced publisher) orders by timestamp
    config.insert_json5("timestamping/enabled", "true")
    return config


def open_session(config: Any) -> Any:
    """Open a Zenoh session; ConfigError (one line) if Zenoh cannot, e.g. a port in use."""
    import zenoh

    try:
        return zenoh.open(config)
    except Exception as err:
        raise ConfigError(f"cannot open the Zenoh session: {_first(err)}",
                          hint="check the endpoint (a port in use? a server not running?)"
                          ) from None


def connect_session(config: Any, endpoint: str, timeout_s: float) -> Any:
    """A client's session on ``config`` (a :func:`peer_config` connecting to ``endpoint``):
    Zenoh retries the link for up to ``timeout_s`` [s] and then gives up. BusError (one line)
    if no link was made: nothing listens there, or the server refused this client (TLS it
    cannot verify, no client certificate for mTLS, wrong user/password): Zenoh does not say
    which, so the message names them all."""
    import zenoh

    config.insert_json5("connect/timeout_ms", json.dumps(max(1, round(timeout_s * 1000))))
    config.insert_json5("connect/exit_on_failure", "true")
    try:
        return zenoh.open(config)
    except Exception as err:
        text = _first(err)
        if "Unable to connect" not in text:
            raise ConfigError(f"cannot open the Zenoh session: {text}",
                              hint="check the endpoint and the Zenoh configuration") from None
        raise BusError(
            f"cannot connect to {endpoint} within {timeout_s:g} s: no 'armik serve' answers "
            "there, or it refused this client (a TLS certificate not signed by the configured "
            "root_ca_certificate, no client certificate for mTLS, or a wrong user/password); "
            "check the endpoint and the client's Zenoh configuration") from None
