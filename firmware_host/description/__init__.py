"""Robot descriptions: one TOML file per robot, validated at load (DESIGN §4)."""
