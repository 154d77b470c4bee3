"""Masks secrets in text before it is logged (re-exported from ``vlinbt.outputs``, the one choke point)."""

from __future__ import annotations

from vlinbt.outputs import MASK, redact, refresh_secrets

__all__ = ["redact", "refresh_secrets", "MASK"]
