"""Ground station: flies show files over MAVLink (imports shows, never planner or torch)."""
