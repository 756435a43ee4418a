"""Conversions at the boundary with the Rust module."""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

TaskConfig = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]


def overrides(config: TaskConfig, what: str) -> Tuple[Optional[str], Optional[str]]:
    """(TOML file, JSON text) for the Rust side: a path is a TOML file, a mapping is the same
    tree as a dict (``{"terrain": {"friction": 0.4}}``)."""
    if config is None:
        return None, None
    if isinstance(config, (str, os.PathLike)):
        return os.fspath(config), None
    if isinstance(config, Mapping):
        return None, json.dumps(dict(config))
    raise TypeError(f"{what} must be a path to a TOML file or a dict, not {type(config).__name__}")


def array(data: bytes, shape: Tuple[int, ...]) -> np.ndarray:
    """Little-endian f64 bytes from Rust as a float64 array of `shape`."""
    return np.frombuffer(data, dtype="<f8").reshape(shape).astype(np.float64, copy=True)


def flags(data: bytes) -> np.ndarray:
    """u8 bytes from Rust as a bool array."""
    return np.frombuffer(data, dtype=np.uint8).astype(bool)


def floats(name: str, values: Any, shape: Tuple[int, ...]) -> bytes:
    """`values` as the f64 bytes Rust reads, checked to have `shape`."""
    a = np.ascontiguousarray(values, dtype="<f8")
    if a.shape != shape:
        raise ValueError(f"{name} has shape {a.shape}; expected {shape}")
    return a.tobytes()
