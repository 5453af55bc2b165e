"""The cube world: its rules engine (pure, batched numpy) and, later, the service running it."""
