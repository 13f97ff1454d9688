"""The lease (one commanding client, others observe) and the exposure rule (beyond localhost only
with TLS or user/password authentication, or --insecure)."""

from __future__ import annotations

import re

import pytest
import zenoh

from armik.errors import ConfigError
from armik.net import session as zs
from armik.net.lease import Lease

A, B = "a" * 32, "b" * 32


def test_one_client_holds_the_lease_until_it_is_silent_past_the_deadline():
    lease = Lease(deadline_s=0.5)
    assert lease.acquire(A, 0.0) and lease.holds(A)
    assert not lease.acquire(B, 0.1) and lease.holds(A)  # B observes
    lease.seen(A, 0.4)
    assert lease.expire(0.85) == ""  # 0.45 s of silence: still A's
    assert not lease.acquire(B, 0.85)
    assert lease.expire(0.95) == A and lease.holder == ""  # 0.55 s: gone
    assert lease.acquire(B, 1.0) and lease.holds(B)
    assert not lease.release(A) and lease.release(B) and lease.holder == ""


def test_a_silent_holder_can_be_replaced_before_the_watchdog_round():
    lease = Lease(deadline_s=0.5)
    lease.acquire(A, 0.0)
    assert lease.acquire(B, 0.6) and lease.holds(B)


def test_a_flood_of_client_ids_is_bounded_and_keeps_the_holder():
    lease = Lease(deadline_s=0.5)
    lease.acquire(A, 0.0)
    for k in range(5 * Lease.MAX_CLIENTS):
        lease.seen(f"{k:032x}", 0.01 + k * 1e-6)
    assert len(lease._seen) == Lease.MAX_CLIENTS
    assert lease.holds(A) and lease.silent_for(A, 0.2) == pytest.approx(0.2)


def _endpoints(*texts):
    return [zs.parse_endpoint(t, "--listen") for t in texts]


@pytest.mark.parametrize("text", ["tcp/127.0.0.1:7447", "tcp/127.8.9.10:1", "tcp/[::1]:7447",
                                  "tcp/localhost:7447", "udp/127.0.0.1:7447"])
def test_loopback_endpoints_need_nothing(text):
    (e,) = _endpoints(text)
    assert e.loopback
    assert zs.check_exposure([e], zenoh.Config(), insecure=False, config_path=None) is None


@pytest.mark.parametrize("text", ["tcp/0.0.0.0:7447", "tcp/192.168.1.20:7447", "tcp/[::]:7447",
                                  "tcp/bench.local:7447"])
def test_beyond_localhost_is_refused_without_protection(text):
    with pytest.raises(ConfigError, match=re.escape(f"refusing to listen on {text} beyond this "
                       "machine without TLS or user/password authentication")):
        zs.check_exposure(_endpoints(text), zenoh.Config(), insecure=False, config_path=None)


def test_insecure_lets_it_through_with_a_warning():
    warn = zs.check_exposure(_endpoints("tcp/0.0.0.0:7447"), zenoh.Config(), insecure=True,
                             config_path=None)
    assert "WITHOUT TLS or authentication (--insecure)" in warn


def test_user_password_authentication_protects_any_link(tmp_path):
    conf = tmp_path / "auth.json5"
    conf.write_text('{ transport: { auth: { usrpwd: { user: "bench", password: "s3cret" } } } }')
    cfg = zs.load_config(conf)
    assert zs.protection(cfg) == "user/password"
    assert zs.check_exposure(_endpoints("tcp/0.0.0.0:7447"), cfg, insecure=False,
                             config_path=conf) is None


def test_tls_protects_tls_endpoints_only(tmp_path):
    conf = tmp_path / "tls.json5"
    conf.write_text('{ transport: { link: { tls: { listen_certificate: "/etc/armik/server.pem",'
                    ' listen_private_key: "/etc/armik/server.key" } } } }')
    cfg = zs.load_config(conf)
    assert zs.protection(cfg) == "TLS"
    assert zs.check_exposure(_endpoints("tls/0.0.0.0:7447"), cfg, insecure=False,
                             config_path=conf) is None
    with pytest.raises(ConfigError, match=re.escape("tcp/0.0.0.0:7448 is not encrypted")):
        zs.check_exposure(_endpoints("tls/0.0.0.0:7447", "tcp/0.0.0.0:7448"), cfg,
                          insecure=False, config_path=conf)


def test_a_user_without_a_password_is_refused_in_one_short_line(tmp_path):
    conf = tmp_path / "half.json5"
    conf.write_text('{ transport: { auth: { usrpwd: { user: "bench" } } } }')
    with pytest.raises(ConfigError, match=re.escape(
                       "Zenoh refused the configuration: Invalid configuration; see "
                       "docs/network.md")) as err:
        zs.load_config(conf)
    assert len(str(err.value)) < 200 + len(str(conf))  # not Zenoh's whole JSON dump


@pytest.mark.parametrize(("text", "match"), [
    ("127.0.0.1:7447", "bad endpoint"), ("tcp/127.0.0.1", "bad endpoint"),
    ("tcp/127.0.0.1:99999", "bad endpoint"), ("serial//dev/ttyUSB0", "bad endpoint"),
])
def test_bad_endpoints_say_how_to_write_one(text, match):
    with pytest.raises(ConfigError, match=f"{match} .*write PROTO/HOST:PORT"):
        zs.parse_endpoint(text, "--listen")


def test_a_config_zenoh_refuses_is_one_line_naming_the_file(tmp_path):
    conf = tmp_path / "bad.json5"
    conf.write_text("{ mode: 42 ")
    with pytest.raises(ConfigError, match=f"{conf}: --config: Zenoh refused the configuration"):
        zs.load_config(conf)
    with pytest.raises(ConfigError, match="no such file"):
        zs.load_config(tmp_path / "missing.json5")
