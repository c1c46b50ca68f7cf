"""Shipped configurations (package data): ``paper.toml``, the default."""
