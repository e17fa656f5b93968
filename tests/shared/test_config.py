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


def test_a_text_field_from_a_file(tmp_path, monkeypatch):
    """TAPA_<SECTION>_<FIELD>_FILE: a secret mounted as a file (compose.yaml's secrets), line end dropped."""
    secret = tmp_path / "password"
    secret.write_text("s3cret: with spaces \n")
    monkeypatch.setenv("TAPA_BUS_PASSWORD_FILE", str(secret))
    monkeypatch.setenv("TAPA_BUS_USER", "sim")
    cfg = load(BusConfig, "bus")
    assert (cfg.user, cfg.password) == ("sim", "s3cret: with spaces ")
    assert load(BusConfig, "bus", password="given").password == "given", "an override still wins"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: None, "TAPA_BUS_PASSWORD_FILE='.*missing': no such file"),
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_text("\n"), "is empty"),
        (lambda p: p.write_bytes(b"\xff\xfe"), "cannot be read"),
    ],
)
def test_a_bad_or_missing_secret_file_is_explained(tmp_path, monkeypatch, make, message):
    path = tmp_path / "missing"
    make(path)
    monkeypatch.setenv("TAPA_BUS_PASSWORD_FILE", str(path))
    with pytest.raises(ConfigError, match=message):
        load(BusConfig, "bus")


def test_a_secret_file_and_its_variable_together_or_on_a_number_are_refused(tmp_path, monkeypatch):
    path = tmp_path / "password"
    path.write_text("x")
    monkeypatch.setenv("TAPA_BUS_PASSWORD_FILE", str(path))
    monkeypatch.setenv("TAPA_BUS_PASSWORD", "y")
    with pytest.raises(ConfigError, match="both TAPA_BUS_PASSWORD and TAPA_BUS_PASSWORD_FILE"):
        load(BusConfig, "bus")
    monkeypatch.delenv("TAPA_BUS_PASSWORD")
    monkeypatch.setenv("TAPA_BUS_CONNECT_TIMEOUT_S_FILE", str(path))
    with pytest.raises(ConfigError, match="only a text field"):
        load(BusConfig, "bus")
