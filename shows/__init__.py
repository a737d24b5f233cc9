"""Show files: the versioned show model, validation, safety checks and exporters (imports nothing of ours)."""
