"""Which Ray to join, and the fast refusal of an address where no cluster answers (no Ray
is started here: the sweep's and the evaluation's tests start one)."""

import socket

import pytest

from agents.ray_cluster import LOCAL, connect, resolve_address


def test_the_address_is_the_argument_else_ray_address_else_local(monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert resolve_address(None) is None
    assert resolve_address("head:6379") == "head:6379"
    monkeypatch.setenv("RAY_ADDRESS", "cluster:6379")
    assert resolve_address(None) == "cluster:6379"
    assert resolve_address("head:6379") == "head:6379"
    assert resolve_address(LOCAL) is None  # "local" starts a Ray of its own, whatever is set
    monkeypatch.setenv("RAY_ADDRESS", LOCAL)
    assert resolve_address(None) is None
    monkeypatch.setenv("RAY_ADDRESS", "")
    assert resolve_address(None) is None


@pytest.mark.parametrize("address", ["here", "ray://host", "host:port"])
def test_a_malformed_address_is_refused(address):
    with pytest.raises(ValueError, match="expected HOST:PORT, ray://HOST:PORT or auto"):
        connect(address)


def test_an_address_nothing_listens_on_is_refused_at_once():
    with socket.socket() as probe:  # a free port: bound, then released
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        with pytest.raises(ValueError, match=f"Ray address '{address}': no Ray cluster answers"):
            connect(address)
