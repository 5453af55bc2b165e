"""Learners (pure) and, later, the worker process that runs one agent over zenoh."""
