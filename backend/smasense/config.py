"""Settings: the one configuration object, built at start-up from flags and SMASENSE_* variables."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[2]


def is_loopback(host: str) -> bool:
    """``localhost`` or a loopback address (127.0.0.0/8, ::1)."""
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


WILDCARD_BINDS = ("0.0.0.0", "::", "")


def served_hosts(settings: "Settings") -> frozenset[str]:
    """The names a request's ``Host`` may carry: the loopback names, the bind address unless it is a
    wildcard, and ``allowed_hosts`` (``*``: any, which gives up the DNS-rebinding guard)."""
    names = {"localhost", "127.0.0.1", "::1", *(h.lower().rstrip(".") for h in settings.allowed_hosts)}
    if settings.host not in WILDCARD_BINDS:
        names.add(settings.host.lower())
    return frozenset(names)


class Settings(BaseSettings):
    """Everything the server needs to start; injectable in tests.

    Each field reads ``SMASENSE_<NAME>`` from the environment; command-line flags override it.
    """

    model_config = SettingsConfigDict(env_prefix="SMASENSE_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    db_url: str = Field(default_factory=lambda: f"sqlite:///{Path.cwd() / 'data' / 'smasense.db'}")
    rig: str = Field("sim", description="'sim' for the simulated rig, or a path to a rig description file")
    rig_id: str = Field("default", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$",
                        description="names this rig's runs in a database shared by several rigs")
    sim_speed: float = Field(1.0, gt=0, le=10000, description="simulated seconds per wall second")
    sim_seed: int | None = Field(None, description="seed of the simulated rig; random when unset")
    sim_bench_seed: int | None = Field(0, description=(
        "the simulated bench: its supplies' and thermocouples' calibration errors, drawn once from this seed and "
        "shared by every run and server on the same bench (docs/simulator.md, 'One bench'); null: from sim_seed"))
    sim_params: Path | None = Field(None, description="JSON/TOML file overriding simulator parameters")
    rate_hz: float = Field(20.0, gt=0, le=5000, description="control loop rate")
    api_token: str | None = Field(None, description="when set, every state-changing request needs it (Bearer)")
    token_for_viewing: bool = Field(False, description="with a token set, reading (GET, the stream) needs it too")
    allowed_origins: list[str] = Field(default_factory=list,
                                       description="browser origins besides the server's own that may open the "
                                                   "WebSocket and send state-changing requests")
    allowed_hosts: list[str] = Field(default_factory=list, description=(
        "host names besides the loopback names and the bind address that requests may carry in Host: the "
        "LAN address or name the lab reaches the server by, a proxy's public name; '*' accepts any"))
    max_upload_mb: float = Field(512.0, gt=0, le=4096, description="largest dataset upload")
    watchdog_s: float = Field(1.0, gt=0.05, le=60, description="loop silent this long (wall s): output to the floor")
    recent_s: float = Field(3600.0, ge=1, le=7 * 24 * 3600,
                            description="how much of the live session's recent samples GET /api/stream/history "
                                        "holds (capped at 5 M rows)")
    overrun_limit_s: float = Field(0.25, gt=0, le=60,
                                   description="output held this long without a new command (rig s) is a fault")
    trip_temperature_C: float = Field(160.0, gt=0, le=400, description="hard trip: output to the floor above this")
    current_floor_A: float = Field(0.2, ge=0, le=5, description="minimum current kept flowing so R = V/i stays defined")
    frontend_dir: Path = REPO_ROOT / "frontend"
    viewer_queue_messages: int = Field(64, ge=2, le=100000, description="per-viewer queue bound (messages)")
    stream_max_hz: float = Field(30.0, gt=0, le=200, description="maximum messages a second to each viewer")
    foxglove_port: int | None = Field(None, ge=0, le=65535, description="publish the live stream to the Foxglove app "
                                      "on this port (0: any free one); off when unset")
    foxglove_host: str = Field("127.0.0.1", description="the Foxglove server's bind address")
    foxglove_allow_remote: bool = Field(False, description="allow a non-loopback foxglove_host: the Foxglove "
                                        "server has no authentication, anyone reaching it sees the rig")

    @field_validator("db_url")
    @classmethod
    def _known_scheme(cls, url: str) -> str:
        if not url.startswith(("sqlite", "postgresql")):
            raise ValueError("db_url must be a sqlite:/// or postgresql:// URL")
        return url

    @model_validator(mode="after")
    def _foxglove_stays_local(self) -> "Settings":
        if self.foxglove_port is not None and not is_loopback(self.foxglove_host) and not self.foxglove_allow_remote:
            raise ValueError(
                f"foxglove_host {self.foxglove_host!r} is not a loopback address, and the Foxglove server "
                "has no authentication: anyone who reaches it sees the rig. Bind it to 127.0.0.1, or allow "
                "it explicitly with --foxglove-allow-remote (SMASENSE_FOXGLOVE_ALLOW_REMOTE=1)"
            )
        return self

    @field_validator("api_token")
    @classmethod
    def _empty_token_is_none(cls, token: str | None) -> str | None:
        if token and not all(33 <= ord(c) < 127 for c in token):
            raise ValueError("api_token must be printable ASCII without spaces: HTTP headers carry it as sent, "
                             "and a browser or curl would send other characters in an encoding of its own")
        return token or None
