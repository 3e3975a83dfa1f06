"""Worlds: maps, scenarios, global paths and local targets (host-side, built once per environment)."""
