from __future__ import annotations

import pytest

from tapa_shared.config import BusConfig, ConfigError, load


def test_defaults_are_loopback_without_multicast(monkeypatch):
    monkeypatch.delenv("TAPA_CONFIG", raising=False)
    cfg = load(BusConfig, "bus")
    assert cfg.connect == ["tcp/127.0.0.1:7447"] and cfg.multicast is False and cfg.mode == "client"


def test_file_then_env_then_overrides(tmp_path, monkeypatch):
    path = tmp_path / "tapa.toml"
    path.write_text('[bus]\nconnect = ["tcp/127.0.0.1:9000"]\nconnect_timeout_s = 5\n')
    assert load(BusConfig, "bus", path).connect == ["tcp/127.0.0.1:9000"]
    assert load(BusConfig, "bus", path).connect_timeout_s == 5.0
    monkeypatch.setenv("TAPA_BUS_CONNECT", "tcp/127.0.0.1:9001,tcp/127.0.0.1:9002")
    monkeypatch.setenv("TAPA_BUS_MULTICAST", "true")
    cfg = load(BusConfig, "bus", path)
    assert cfg.connect == ["tcp/127.0.0.1:9001", "tcp/127.0.0.1:9002"] and cfg.multicast is True
    assert load(BusConfig, "bus", path, mode="peer").mode == "peer"


@pytest.mark.parametrize(
    "text, message",
    [
        ("[bus]\nconect = []\n", "unknown keys"),
        ("[bus]\nmulticast = 'yes'\n", "must be bool"),
        ("[bus\n", "not valid TOML"),
    ],
)
def test_bad_files_are_explained(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load(BusConfig, "bus", path)


def test_bad_env_value(monkeypatch):
    monkeypatch.setenv("TAPA_BUS_CONNECT_TIMEOUT_S", "soon")
    with pytest.raises(ConfigError, match="TAPA_BUS_CONNECT_TIMEOUT_S"):
        load(BusConfig, "bus")


def test_missing_file():
    with pytest.raises(ConfigError, match="does not exist"):
        load(BusConfig, "bus", "/nonexistent/tapa.toml")
