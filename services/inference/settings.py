"""Typed service settings, checked at start-up: from keyword values (the ``serve`` flags)
first, then the environment (``GRAINHEAT_<FIELD>``, e.g. ``GRAINHEAT_API_TOKEN``), then the
defaults (pydantic-settings)."""
from __future__ import annotations

import ipaddress
from pathlib import Path

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from .flags import TUNABLE as T


class ServiceSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GRAINHEAT_", frozen=True, extra="forbid")

    model_path: Path = Field(description="the .onnx file; its card must sit beside it")
    host: str = Field(T["host"][1], description=T["host"][2])
    port: int = Field(T["port"][1], ge=0, le=65535, description=T["port"][2])
    db_path: Path | None = Field(None, description="the registry a reload by sha256 looks "
                                                   "models up in (default: the shipped database)")
    token: str | None = Field(None, description="API token (GRAINHEAT_API_TOKEN)",
                              validation_alias=AliasChoices("token", "GRAINHEAT_API_TOKEN"))
    admin_token: str | None = Field(None, description="token of the admin routes "
                                                      "(GRAINHEAT_ADMIN_TOKEN)")
    max_items: int = Field(T["max_items"][1], ge=1, description=T["max_items"][2])
    max_body_bytes: int = Field(T["max_body_bytes"][1], ge=1024,
                                description=T["max_body_bytes"][2])
    body_timeout: float = Field(T["body_timeout"][1], gt=0, description=T["body_timeout"][2])
    header_timeout: float = Field(T["header_timeout"][1], gt=0,
                                  description=T["header_timeout"][2])
    keep_alive_timeout: int = Field(T["keep_alive_timeout"][1], ge=1,
                                    description=T["keep_alive_timeout"][2])
    limit_concurrency: int = Field(T["limit_concurrency"][1], ge=1,
                                   description=T["limit_concurrency"][2])
    graceful_timeout: int = Field(T["graceful_timeout"][1], ge=0,
                                  description=T["graceful_timeout"][2])
    access_log: bool = Field(T["access_log"][1], description=T["access_log"][2])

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
