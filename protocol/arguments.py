"""Argument types shared by every igrl command line (the orchestrator's, the world
service's, the worker's): each refuses a bad value with a message saying what is accepted,
which argparse prints on one line before exiting with status 2."""

from __future__ import annotations

import argparse
import json
import math


def int_in(low: int, high: int | None = None):
    """An integer in low..high (no upper bound when high is None)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low or (high is not None and value > high):
            span = f"in {low}..{high}" if high is not None else f"of at least {low}"
            raise argparse.ArgumentTypeError(f"must be an integer {span}, got {value}")
        return value
    parse.__name__ = "integer"
    return parse


def float_in(low: float, high: float, high_open: bool = False):
    """A finite number in [low, high] (or [low, high) with high_open)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value < low or value > high or (high_open and value == high):
            span = f"[{low:g}, {high:g}{')' if high_open else ']'}"
            raise argparse.ArgumentTypeError(f"must be a finite number in {span}, got {text}")
        return value
    parse.__name__ = "number"
    return parse


def run_id(text: str) -> str:
    """A run id (protocol.keys.check_run_id)."""
    from .keys import check_run_id

    try:
        return check_run_id(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def endpoint(text: str) -> str:
    """A zenoh endpoint such as tcp/127.0.0.1:7447."""
    from .session import check_endpoint

    try:
        return check_endpoint(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def json_object(text: str) -> dict:
    """A JSON object, as '{"alpha": 0.3}'."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON: {error}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object like '{{\"alpha\": 0.3}}', got {text!r}")
    return value
