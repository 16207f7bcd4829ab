"""How the replay buffer stores each batch field: compact dtypes that decode to the scheme's.

A codec turns a field's tensor (scheme dtype) into its stored form on insert and back on
sample. Integer fields are stored as int16, exactly, and uint8 masks as themselves;
observations are stored as configured by ``buffer_obs_dtype`` (float32, float16, or uint8
quantised over the env's declared ``obs_bound``; docs/performance.md measures the memory and
the effect on learning), or not at all (``units``: components/rebuilt.py). Encoding checks its input, so a value that the stored form cannot
hold raises an error naming the field instead of being silently wrapped or clipped.
"""
from __future__ import annotations

import torch


class ExactCodec:
    """Stores a field as ``stored`` dtype and decodes it to ``decoded``; lossless for the
    values it accepts (every value for a same-dtype codec)."""

    def __init__(self, stored: torch.dtype, decoded: torch.dtype):
        self.stored = stored
        self.decoded = decoded

    def encode(self, field: str, value: torch.Tensor) -> torch.Tensor:
        return value.to(self.stored)

    def decode(self, value: torch.Tensor) -> torch.Tensor:
        return value.to(self.decoded)


class IntegerCodec(ExactCodec):
    """An integer field (actions, options) in a narrower integer dtype; refuses values it cannot hold."""

    def encode(self, field: str, value: torch.Tensor) -> torch.Tensor:
        info = torch.iinfo(self.stored)
        if value.numel() and (int(value.min()) < info.min or int(value.max()) > info.max):
            raise ValueError(f"batch field '{field}' holds values in [{int(value.min())}, {int(value.max())}], "
                             f"beyond the {self.stored} range of its replay storage")
        return value.to(self.stored)


class Float16Codec(ExactCodec):
    """Floats stored as float16 (11 significant bits); refuses finite values beyond its range."""

    def __init__(self, decoded: torch.dtype = torch.float32):
        super().__init__(torch.float16, decoded)

    def encode(self, field: str, value: torch.Tensor) -> torch.Tensor:
        stored = value.to(self.stored)
        if not bool((torch.isfinite(stored) | ~torch.isfinite(value)).all()):
            raise ValueError(f"batch field '{field}' holds values beyond float16's range "
                             f"(max |x| = {float(value.abs().max()):g}); use buffer_obs_dtype=float32")
        return stored


class Quantized8Codec(ExactCodec):
    """Floats in ``[-bound, bound]`` stored as uint8 codes ``round(127 x / bound) + 127``.

    Decodes to ``(code - 127) * bound / 127``: -bound, 0 and bound are exact, any other value is
    within half a code step (``bound / 254``) of the original. A value beyond the bound by less
    than half a step is saturated (its error stays below one step: SMACv2-style spawns put a
    unit up to 0.05% of the map outside it on reset); anything further out is refused (the env's
    declared bound is wrong, or its observations are not normalised).
    """

    def __init__(self, bound: float, decoded: torch.dtype = torch.float32):
        super().__init__(torch.uint8, decoded)
        if not bound > 0:
            raise ValueError(f"a quantised field needs a positive bound, got {bound}")
        self.bound = float(bound)

    def encode(self, field: str, value: torch.Tensor) -> torch.Tensor:
        largest = float(value.abs().max()) if value.numel() else 0.0
        if not largest <= self.bound * (1 + 1 / 254):
            raise ValueError(f"batch field '{field}' holds |x| = {largest:g}, outside the bound {self.bound:g} "
                             f"that uint8 storage quantises over; use buffer_obs_dtype=float16")
        codes = torch.round(value * (127.0 / self.bound)).clamp_(-127, 127) + 127
        return codes.to(self.stored)

    def decode(self, value: torch.Tensor) -> torch.Tensor:
        return (value.to(self.decoded) - 127) * (self.bound / 127.0)


UNITS = "units"  # no observations stored: the env's unit snapshot, obs and state rebuilt from it (components.scheme)
OBS_DTYPES = ("float32", "float16", "uint8", UNITS)


def observation_codec(name: str, obs_bound: float | None) -> ExactCodec:
    """The codec of ``buffer_obs_dtype`` ``name`` (any but ``units``, which stores no
    observations: components.scheme); uint8 needs the env's ``obs_bound``."""
    if name == "float32":
        return ExactCodec(torch.float32, torch.float32)
    if name == "float16":
        return Float16Codec()
    if name == "uint8":
        if obs_bound is None:
            raise ValueError("buffer_obs_dtype 'uint8' needs an env that declares obs_bound (SMAX does; "
                             "this env does not): use float16 or float32")
        return Quantized8Codec(obs_bound)
    raise ValueError(f"buffer_obs_dtype must be one of {list(OBS_DTYPES)}, got '{name}'")


def field_codec(info: dict) -> ExactCodec:
    """A scheme entry's codec: its ``storage`` if given, int16 for integer fields, else its dtype."""
    if info.get("storage") is not None:
        return info["storage"]
    dtype = info.get("dtype", torch.float32)
    if dtype in (torch.int64, torch.int32):
        return IntegerCodec(torch.int16, dtype)
    return ExactCodec(dtype, dtype)
