"""Typed service settings, checked at start-up (STYLE.md practice 11)."""
from __future__ import annotations

import ipaddress
import os
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator


class ServiceSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    model_path: Path = Field(description="the .onnx file; its card must sit beside it")
    host: str = Field("127.0.0.1", description="bind address")
    port: int = Field(8000, ge=0, le=65535)
    token: str | None = Field(None, description="API token (GRAINHEAT_API_TOKEN)")
    max_items: int = Field(1_000_000, ge=1, description="largest batch")
    max_body_bytes: int = Field(64 * 1024 * 1024, ge=1024, description="largest request body")

    @model_validator(mode="after")
    def _token_off_loopback(self):
        if not _is_loopback(self.host) and not self.token:
            raise ValueError(f"binding {self.host} (not loopback) requires an API token: set "
                             "GRAINHEAT_API_TOKEN")
        return self

    @classmethod
    def from_env(cls, **values) -> ServiceSettings:
        token = values.pop("token", None) or os.environ.get("GRAINHEAT_API_TOKEN") or None
        return cls(token=token, **values)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
