"""Helpers every kdf package shares: units and constants, input checks, YAML configuration,
progress display and process pools (pure Python)."""
