"""Launching runs: the in-process batched runner, experiments and the `igrl` command line."""
