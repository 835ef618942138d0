"""Settings from SMASENSE_* variables and flags; the repository layout the README promises."""

from pathlib import Path

import pytest
import yaml
from pydantic import ValidationError

from smasense.cli import build_parser
from smasense.config import Settings

REPO = Path(__file__).resolve().parents[2]


def test_environment_variables_configure_the_server(monkeypatch):
    monkeypatch.setenv("SMASENSE_PORT", "9123")
    monkeypatch.setenv("SMASENSE_SIM_SPEED", "4")
    monkeypatch.setenv("SMASENSE_DB_URL", "sqlite:////tmp/x.db")
    monkeypatch.setenv("SMASENSE_API_TOKEN", "abc")
    s = Settings()
    assert (s.port, s.sim_speed, s.db_url, s.api_token, s.host) == (
        9123,
        4.0,
        "sqlite:////tmp/x.db",
        "abc",
        "127.0.0.1",
    )
    assert Settings(port=8001).port == 8001       # flags override the environment


def test_bad_settings_are_refused():
    with pytest.raises(ValidationError):
        Settings(db_url="mysql://x")
    with pytest.raises(ValidationError):
        Settings(sim_speed=0)


def test_cli_serve_has_the_documented_flags():
    args = build_parser().parse_args(["serve", "--host", "0.0.0.0", "--port", "1", "--rig", "sim",
                                      "--db", "sqlite:///a.db", "--sim-speed", "3"])
    assert (args.host, args.port, args.rig, args.db, args.sim_speed) == ("0.0.0.0", 1, "sim", "sqlite:///a.db", 3.0)


def test_compose_file_runs_the_app_with_the_documented_settings():
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    app = compose["services"]["app"]
    assert (REPO / app["build"] / "Dockerfile").exists()
    env = app["environment"]
    assert {"SMASENSE_HOST", "SMASENSE_PORT", "SMASENSE_DB_URL", "SMASENSE_RIG"} <= set(env)
    for name in env:
        assert name.removeprefix("SMASENSE_").lower() in Settings.model_fields
    assert "smasense" in (REPO / "Dockerfile").read_text()
    assert compose["services"]["db"]["image"].startswith("postgres")


def test_readme_opens_with_the_two_commands():
    head = (REPO / "README.md").read_text().split("\n")[:8]
    assert any(line.startswith("make run") for line in head)
    assert any(line.startswith("make test") for line in head)
