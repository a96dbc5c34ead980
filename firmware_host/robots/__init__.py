"""Robot descriptions shipped as package data (hexapod.toml, quadruped.toml)."""
