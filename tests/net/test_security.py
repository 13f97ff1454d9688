"""The security set-ups of docs/network.md, exactly as written there (the test reads the
configuration blocks from the document and only points ``/etc/armik/`` at a temporary folder),
on the loopback: TLS with a CA and certificates made here (mTLS: the server checks the client's
certificate too), and user/password authentication. The right client connects and mirrors;
a wrong one is refused with one line, after the connect timeout, never a hang."""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest

from armik.errors import BusError
from armik.net.client import RemoteArm

from .certs import TestCA
from .conftest import ROOT, Proc, free_port, running, served, sim_for, wait_for

pytestmark = pytest.mark.timeout(240)
DOC = ROOT / "docs" / "network.md"
REFUSED = "cannot connect to {ep} within 3 s: no 'armik serve' answers there, or it refused"


def doc_block(first_line: str) -> str:
    """The fenced block of docs/network.md whose first line starts with ``first_line``."""
    for body in re.findall(r"```[a-z0-9]*\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S):
        if body.startswith(first_line):
            return body
    raise AssertionError(f"docs/network.md has no block starting {first_line!r}")


def doc_file(name: str, folder: Path, comment: str = "//") -> Path:
    """docs/network.md's ``name`` block written to ``folder`` with /etc/armik/ -> folder."""
    out = folder / name
    out.write_text(doc_block(f"{comment} {name}").replace("/etc/armik/", f"{folder}/"),
                   encoding="utf-8")
    return out


def tick(deg: float) -> int:
    return round(2048 + deg * 4096 / 360)


def goals(bus) -> list[int]:
    return [bus.servo(i).read_register("Goal Position") for i in (1, 2, 3)]


def test_tls_with_client_certificates_as_documented(planar_cfg, serve, tmp_path):
    ca = TestCA(tmp_path)
    ca.issue("bench", server=True)
    ca.issue("laptop", server=False)
    bench, laptop = doc_file("bench_tls.json5", tmp_path), doc_file("laptop_tls.json5", tmp_path)
    assert "enable_mtls: true" in bench.read_text() and "enable_mtls: true" in laptop.read_text()
    bus = sim_for(planar_cfg)
    ep = f"tls/127.0.0.1:{free_port()}"
    with served(serve(bus), "--listen", ep, "--config", str(bench)) as (srv, _):
        # the documented laptop connects and mirrors
        target = [tick(10), tick(-20), tick(30)]
        with running("mirror", "--remote", ep, "--remote-config", str(laptop), "--no-view",
                     "--pose-deg", "10,-20,30") as m:
            wait_for(lambda: goals(bus) == target or m.p.poll() is not None, 90,
                     "the pose over TLS")
            assert m.p.poll() is None, m.text()
            m.p.send_signal(signal.SIGINT)
            assert m.wait(60) == 130, m.text()
        # no configuration (no CA to trust the server, no certificate): one line, exit 2 after
        # the CLI's 10 s connect timeout (checked below, after the cases meanwhile)
        r = Proc("mirror", "--remote", ep, "--no-view")
        # the CA but no client certificate; a client certificate from another CA
        (tmp_path / "ca_only.json5").write_text(
            f'{{ transport: {{ link: {{ tls: {{ root_ca_certificate: "{ca.path}" }} }} }} }}')
        rogue_dir = tmp_path / "rogue"
        rogue_dir.mkdir()
        TestCA(rogue_dir).issue("laptop", server=False)
        (rogue_dir / "laptop_tls.json5").write_text(
            laptop.read_text().replace(f"{tmp_path}/laptop", f"{rogue_dir}/laptop"))
        for conf in (tmp_path / "ca_only.json5", rogue_dir / "laptop_tls.json5"):
            with pytest.raises(BusError, match=re.escape(REFUSED.format(ep=ep))):
                RemoteArm(ep, config=conf, timeout_s=3).open()
        assert r.wait(90) == 2, r.text()
        assert len(r.err) == 1 and r.err[0].startswith(
            f"armik: error: cannot connect to {ep} within 10 s"), r.text()
        assert srv.p.poll() is None and not any("Traceback" in e for e in srv.err), srv.text()


def test_user_password_authentication_as_documented(planar_cfg, serve, tmp_path):
    """The right credentials connect; a wrong password, or none, is refused in one line."""
    clients = doc_block("# /etc/armik/clients.txt")
    (tmp_path / "clients.txt").write_text(clients.split("\n", 1)[1], encoding="utf-8")
    bench = doc_file("bench_auth.json5", tmp_path)
    laptop = doc_file("laptop_auth.json5", tmp_path)
    secret = re.search(r'password: "([^"]+)"', laptop.read_text()).group(1)
    assert f"laptop:{secret}\n" in clients
    wrong = tmp_path / "wrong.json5"
    wrong.write_text(laptop.read_text().replace(secret, "not-" + secret))
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--config", str(bench)) as (srv, ep):
        with RemoteArm(ep, config=laptop, timeout_s=60) as c:
            assert c.joints == ("j1", "j2", "j3")
            c.wait_present(30)
        r = Proc("mirror", "--remote", ep, "--remote-config", str(wrong), "--no-view")
        for conf in (wrong, None):  # while the CLI waits out its 10 s
            with pytest.raises(BusError, match=re.escape(REFUSED.format(ep=ep))):
                RemoteArm(ep, config=conf, timeout_s=3).open()
        assert r.wait(90) == 2, r.text()
        assert len(r.err) == 1 and "wrong user/password" in r.err[0], r.text()
        assert srv.p.poll() is None, srv.text()
