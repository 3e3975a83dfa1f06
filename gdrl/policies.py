"""Scripted policies; they live in :mod:`gdrl.baselines` (this name is kept for imports)."""

from __future__ import annotations

from gdrl.baselines import PursuitPolicy

__all__ = ["PursuitPolicy"]
