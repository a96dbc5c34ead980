"""The MuJoCo physics twin of both robots (issue 8): models, a plant, batched stepping."""
