"""Server settings: one pydantic-settings class, environment prefix ``HEXAPLAN_``.

Nothing is built at import: ``Settings()`` reads the environment when called, and
:func:`app.main.create_app` takes the instance. The class refuses unsafe
combinations (a non-loopback host with no token) instead of starting with them.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost"}


def is_loopback(host: str) -> bool:
    """``True`` for 127.0.0.0/8, ::1 and the name localhost; ``0.0.0.0`` is not loopback."""
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class Settings(BaseSettings):
    """Everything the API server, its job runner and its limits are configured by.

    Environment: ``HEXAPLAN_<FIELD>`` (e.g. ``HEXAPLAN_DATABASE_URL``,
    ``HEXAPLAN_API_TOKENS=tok1,tok2``).
    """

    model_config = SettingsConfigDict(env_prefix="HEXAPLAN_", extra="ignore", frozen=True)

    host: str = Field("127.0.0.1", description="address to bind")
    port: int = Field(8000, ge=0, le=65535)
    viser_enabled: bool = Field(True, description="run the viser 3D scene server")
    viser_host: str = Field(
        "127.0.0.1", description="address of the 3D scene server (it has no authentication)"
    )
    viser_port: int = Field(
        8080, ge=0, le=65535, description="3D scene port; 0 = a free port, busy = the next one"
    )
    sqlite_path: Path = Field(Path("hexaplan.db"), description="embedded database file")
    database_url: str | None = Field(
        None,
        description="any SQLAlchemy URL; a postgresql:// URL routes jobs through procrastinate",
    )
    api_tokens: Annotated[list[SecretStr], NoDecode] = Field(
        default_factory=list, description="bearer tokens accepted (comma separated)"
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="allowed browser origins; none by default"
    )
    max_body_bytes: int = Field(1_000_000, ge=1024, le=100_000_000)
    max_obstacles: int = Field(200, ge=0, le=200, description="keep-out spheres per case")
    max_samples: int = Field(
        200_000, ge=100, le=10_000_000, description="trajectory / schedule samples a plan may ask"
    )
    plan_time_budget_s: float = Field(
        300.0, gt=0.0, le=86_400.0, description="wall time a plan or benchmark job may take"
    )
    job_workers: int = Field(2, ge=1, le=64, description="local process pool size")
    queue_max: int = Field(16, ge=1, le=100_000, description="queued jobs before 503")
    max_repetitions: int = Field(100, ge=1, le=10_000, description="benchmark repetitions")
    page_max: int = Field(100, ge=1, le=1000)
    static_dir: Path | None = Field(
        None, description="the clinician page's files (default: static/ beside the app package)"
    )
    stalled_after_s: float = Field(
        60.0, gt=0.0, le=86_400.0, description="queue: a worker silent this long is dead"
    )

    @model_validator(mode="before")
    @classmethod
    def _split_lists(cls, data: object) -> object:
        if isinstance(data, dict):
            for key in ("api_tokens", "cors_origins"):
                value = data.get(key)
                if isinstance(value, str):
                    data[key] = [v.strip() for v in value.split(",") if v.strip()]
        return data

    @model_validator(mode="after")
    def _refuse_unsafe(self) -> Settings:
        if not is_loopback(self.host) and not self.api_tokens:
            raise ValueError(
                f"host {self.host!r} is not a loopback address and no API token is set: "
                "set HEXAPLAN_API_TOKENS (or bind 127.0.0.1)"
            )
        if self.viser_enabled and not is_loopback(self.viser_host) and not self.api_tokens:
            raise ValueError(
                f"viser_host {self.viser_host!r} is not a loopback address and no API token "
                "is set: set HEXAPLAN_API_TOKENS (or bind the 3D scene to 127.0.0.1)"
            )
        for token in self.api_tokens:
            if len(token.get_secret_value()) < 16:
                raise ValueError("an API token must be at least 16 characters long")
        return self

    @property
    def url(self) -> str:
        """The SQLAlchemy URL in use (the SQLite file unless ``database_url`` is set)."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{self.sqlite_path}"

    @property
    def uses_queue(self) -> bool:
        """Jobs go through procrastinate (PostgreSQL) rather than the local pool."""
        return self.url.startswith(("postgresql", "postgres"))
