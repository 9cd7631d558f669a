"""The engine's input rules: seeds, swarm counts and action arrays (each ValueError names
the input). Used by the engine and by every face that takes seeds or actions first."""

from __future__ import annotations

import numpy as np

from swarm_env.validation import as_array, scalar

MAX_SEED = 2 ** 63 - 1  # numpy's SeedSequence takes non-negative integers; we cap at int64
MAX_ENGINE_UAVS = 2 ** 22
"""Most UAVs (``num_swarms * rows * cols``) in one engine: 116,508 swarms of 36 UAVs."""
BYTES_PER_UAV = 2400
"""Memory one UAV takes in a numpy-backend step (measured at 36 UAVs a swarm), for the
estimate in the ``num_swarms`` message."""


def check_num_swarms(num_swarms, num_uavs: int) -> int:
    """``num_swarms`` as an int in [1, MAX_ENGINE_UAVS // num_uavs]; ValueError naming
    ``num_swarms``, its range and the memory it would take otherwise."""
    num_swarms = scalar(num_swarms)
    most = MAX_ENGINE_UAVS // num_uavs
    rule = f"an integer in [1, {most}] for {num_uavs} UAVs a swarm"
    if isinstance(num_swarms, (bool, np.bool_)) or not isinstance(
            num_swarms, (int, np.integer)) or num_swarms < 1:
        raise ValueError(f"num_swarms must be {rule} (got {num_swarms!r})")
    if num_swarms > most:
        need = int(num_swarms) * num_uavs * BYTES_PER_UAV / 2 ** 30
        raise ValueError(f"num_swarms must be {rule}, at most {MAX_ENGINE_UAVS} UAVs in one "
                         f"engine (got {num_swarms!r}: {int(num_swarms) * num_uavs} UAVs, "
                         f"about {need:,.0f} GiB)")
    return int(num_swarms)


def check_seed(seed, what: str = "seed") -> int | None:
    """``seed`` as an int in [0, 2**63 - 1] or None (a 0-d integer array or tensor counts as
    its integer); ValueError naming ``what`` otherwise."""
    seed = scalar(seed)
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what} must be an integer in [0, {MAX_SEED}] or None, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"{what} must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)


def number_array(values, what: str = "actions", kinds: str = "biuf") -> np.ndarray:
    """``values`` as an array, not converted (a tensor detached and on the host:
    :func:`~swarm_env.validation.as_array`); ValueError naming ``what`` unless its dtype
    kind is one of ``kinds`` (default bool, int, float: not strings, complex numbers,
    objects or ragged lists)."""
    try:
        arr = as_array(values)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"{what} must be an array of real numbers: {exc}") from None
    if arr.dtype.kind not in kinds:
        raise ValueError(f"{what} must be real numbers, got an array of dtype {arr.dtype}")
    return arr


def real_array(values, what: str = "actions") -> np.ndarray:
    """``values`` as a float64 array; ValueError naming ``what`` unless they are real
    numbers (:func:`number_array`)."""
    return number_array(values, what).astype(float, copy=False)


__all__ = ["BYTES_PER_UAV", "MAX_ENGINE_UAVS", "MAX_SEED", "check_num_swarms", "check_seed",
           "number_array", "real_array"]
