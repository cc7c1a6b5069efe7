"""Typed service settings, checked at start-up: from keyword values (the ``serve`` flags)
first, then the environment (``GRAINHEAT_<FIELD>``, e.g. ``GRAINHEAT_API_TOKEN``), then the
defaults (pydantic-settings)."""
from __future__ import annotations

import ipaddress
from pathlib import Path

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class ServiceSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GRAINHEAT_", frozen=True, extra="forbid")

    model_path: Path = Field(description="the .onnx file; its card must sit beside it")
    host: str = Field("127.0.0.1", description="bind address")
    port: int = Field(8000, ge=0, le=65535)
    db_path: Path | None = Field(None, description="the registry a reload by sha256 looks "
                                                   "models up in (default: the shipped database)")
    token: str | None = Field(None, description="API token (GRAINHEAT_API_TOKEN)",
                              validation_alias=AliasChoices("token", "GRAINHEAT_API_TOKEN"))
    admin_token: str | None = Field(None, description="token of the admin routes "
                                                      "(GRAINHEAT_ADMIN_TOKEN)")
    max_items: int = Field(1_000_000, ge=1, description="largest batch, items")
    max_body_bytes: int = Field(64 * 1024 * 1024, ge=1024, description="largest request body, "
                                                                       "bytes")
    body_timeout: float = Field(10.0, gt=0, description="a request body must arrive within "
                                                        "this many seconds (else 408)")
    header_timeout: float = Field(10.0, gt=0, description="a connection must send a request's "
                                                          "headers within this many seconds")
    keep_alive_timeout: int = Field(5, ge=1, description="idle keep-alive connections are "
                                                         "closed after this many seconds")
    limit_concurrency: int = Field(512, ge=1, description="connections and tasks at once; "
                                                          "beyond, new requests get a 503")
    graceful_timeout: int = Field(10, ge=0, description="on SIGTERM, in-flight requests get "
                                                        "this many seconds to finish")
    access_log: bool = Field(False, description="one JSON line per request (logger "
                                                "grainheat.access)")

    @model_validator(mode="after")
    def _token_off_loopback(self):
        if not _is_loopback(self.host) and not self.token:
            raise ValueError(f"binding {self.host} (not loopback) requires an API token: set "
                             "GRAINHEAT_API_TOKEN")
        return self

    @model_validator(mode="after")
    def _admin_token_apart(self):
        if self.admin_token and self.admin_token == self.token:
            raise ValueError("GRAINHEAT_ADMIN_TOKEN must differ from GRAINHEAT_API_TOKEN")
        return self

    @field_validator("token", "admin_token", mode="before")
    @classmethod
    def _empty_token_is_none(cls, value):
        return value or None

    @classmethod
    def from_env(cls, **values) -> ServiceSettings:
        """The given values, and the environment for the others."""
        return cls(**values)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
