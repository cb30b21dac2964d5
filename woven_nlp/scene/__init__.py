"""Frozen, validated input: the scene schema, weaves, load limits, TOML, errors, presets."""
