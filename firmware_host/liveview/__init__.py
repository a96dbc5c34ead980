"""``gaitd foxglove``: a robot's Zenoh telemetry served live to Foxglove (issue 14)."""
