"""Robot descriptions: one TOML file per robot, validated at load (docs/design.md §5)."""
