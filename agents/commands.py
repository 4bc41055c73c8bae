"""Subcommands of this package for the ``armbench`` command line (placeholder: filled by the issue that builds it)."""

from __future__ import annotations

from typing import Any


def register(sub: Any) -> None:
    """Add this package's subcommands to the ``armbench`` subparsers ``sub``."""
