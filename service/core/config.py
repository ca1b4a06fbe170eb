"""The service's one settings object (pydantic-settings, read from WAVETANK_* environment variables).

`Settings()` refuses an unsafe configuration instead of starting with it: binding a
non-loopback address without a bearer token is an error, not a warning.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Annotated

from pydantic import AliasChoices, Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from engine.case import MAX_DURATION_S, MAX_PARTICLES

LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost", "ip6-loopback"}
MIN_TOKEN_LENGTH = 16  # for a service reachable beyond this machine


def is_loopback(host: str) -> bool:
    host = host.strip().strip("[]")
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Settings(BaseSettings):
    """Everything the service reads from its environment; defaults are safe for a laptop."""

    model_config = SettingsConfigDict(env_prefix="WAVETANK_", extra="ignore", populate_by_name=True)

    data_dir: Path = Field(Path("./var"), validation_alias=AliasChoices("WAVETANK_DATA", "data_dir"),
                           description="registry, store and study reports live here (WAVETANK_DATA)")
    scheduler: str | None = Field(None, description="address of an external Dask scheduler; none: embedded LocalCluster")
    token: SecretStr | None = Field(None, description="bearer token for the write endpoints (WAVETANK_TOKEN)")
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    workers: int | None = Field(None, ge=1, le=1024, description="embedded cluster size; none: one worker per core")

    max_particles: int = Field(500_000, ge=1, le=MAX_PARTICLES, description="largest estimated particle count per run")
    max_duration_s: float = Field(120.0, gt=0, le=MAX_DURATION_S, description="longest simulated duration per run (s)")
    max_queued_per_client: int = Field(100, ge=1, description="queued + running runs one client may have")
    max_study_runs: int = Field(64, ge=1, description="most runs one study may expand to")
    max_body_bytes: int = Field(1_000_000, ge=1024, description="request bodies above this get 413")
    max_json_depth: int = Field(32, ge=4, description="request bodies nested deeper than this get 422")
    max_retries: int = Field(2, ge=0, le=10, description="a run that raises is re-submitted this many times, then failed")
    poll_interval_s: float = Field(0.5, gt=0, le=10)
    shutdown_timeout_s: float = Field(3.0, gt=0, le=60, description="longest wait for the job runner and the Dask "
                                                                    "client to stop on shutdown")
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="origins allowed by CORS (comma-separated); empty: CORS off")
    allowed_hosts: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="Host header names accepted besides loopback (comma-separated), "
                                          "e.g. the name a reverse proxy forwards")
    max_particle_steps: float = Field(1e10, gt=0, le=1e15, allow_inf_nan=False,
                                      description="largest estimated particles x time steps per run")
    max_output_samples: int = Field(10_000_000, ge=1, description="largest estimated (gauges + probes) x output "
                                                                  "times per run")
    allow_insecure_scheduler: bool = Field(
        False, description="accept a plain tcp:// external scheduler that is not on loopback (no TLS)")

    @field_validator("token", mode="before")
    @classmethod
    def _empty_token_is_none(cls, v):
        if isinstance(v, str) and not v.strip():
            return None
        return v

    @field_validator("scheduler", mode="before")
    @classmethod
    def _empty_scheduler_is_none(cls, v):
        if isinstance(v, str) and not v.strip():
            return None
        return v

    @field_validator("cors_origins", "allowed_hosts", mode="before")
    @classmethod
    def _split_origins(cls, v):
        if isinstance(v, str):
            return [o.strip() for o in v.split(",") if o.strip()]
        return v

    @model_validator(mode="after")
    def _refuse_unsafe(self) -> "Settings":
        if not is_loopback(self.host):
            if self.token is None:
                raise ValueError(
                    f"refusing to bind {self.host}, which is not loopback, without a token: "
                    "set WAVETANK_TOKEN (e.g. WAVETANK_TOKEN=$(openssl rand -hex 32))")
            if len(self.token.get_secret_value()) < MIN_TOKEN_LENGTH:
                raise ValueError(f"WAVETANK_TOKEN must be at least {MIN_TOKEN_LENGTH} characters when binding {self.host}")
        if "*" in self.cors_origins and self.token is not None:
            raise ValueError("cors_origins: '*' is not allowed together with a token; list the origins")
        if self.scheduler is not None and not self.allow_insecure_scheduler and not self.scheduler.endswith(".json"):
            from workflows.cluster import insecure_scheduler_reason

            reason = insecure_scheduler_reason(self.scheduler)
            if reason:
                raise ValueError(reason)
        return self

    # ------------------------------------------------------------- derived paths
    @property
    def registry_path(self) -> Path:
        return self.data_dir / "registry.sqlite"

    @property
    def store_root(self) -> Path:
        return self.data_dir / "store"

    @property
    def control_dir(self) -> Path:
        """Per-run progress and cancel flags, shared with the workers (same file system as the store)."""
        return self.data_dir / "jobs"

    @property
    def studies_dir(self) -> Path:
        return self.data_dir / "studies"

    def token_value(self) -> str | None:
        return self.token.get_secret_value() if self.token is not None else None
