"""The `igrl` subcommands, one module per family; `orchestrator.cli` parses and dispatches."""
