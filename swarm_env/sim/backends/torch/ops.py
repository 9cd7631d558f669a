"""torch support of the torch backend: the shared scalar-style formulas run on tensors.

The functions of :mod:`swarm_env.sim.dynamics` named ``_...`` (eq. 2, RK4, the eq. 19-21
attitude loop, the speed governor), :func:`swarm_env.sim.coverage.interval_overlap` and
:func:`swarm_env.sim.reward.repair_potential` are written in scalar style: they only call
``np.sqrt``, ``np.sin``, ``np.maximum`` and a few more, on numbers or on arrays alike. numpy
runs them vectorised, numba compiles them (:mod:`swarm_env.sim.physics`), and this module
runs the *same code objects* on torch tensors: :func:`rebind` gives each function a copy
of its module's globals in which ``np`` is :data:`TORCH_AS_NUMPY`, a namespace of those
few names implemented with torch, and in which the helpers call each other's rebound
copies (as :func:`swarm_env.sim.physics._get_numba_kernel` wires the compiled ones). So
the torch physics has no twin: a change in ``dynamics.py`` reaches all three backends
(:meth:`swarm_env.sim.backends.torch.step.Stages.physics` is the substep loop of
``physics.integrate``). ``torch.compile`` traces through the rebound code as through any
Python, so the compiled physics is the same source again.

This module imports torch; only the torch backend imports it (``backend="torch"``).
"""

from __future__ import annotations

import math
import types

import torch

from swarm_env.sim import coverage, dynamics, physics, reward

Tensor = torch.Tensor

DTYPES = {"float64": torch.float64, "float32": torch.float32}


def _elementwise(on_tensor, on_number):
    """One numpy ufunc name: ``on_tensor`` for tensors, ``on_number`` for plain numbers."""
    def apply(x):
        return on_tensor(x) if isinstance(x, Tensor) else on_number(x)
    return apply


def _maximum(a, b):
    """``np.maximum`` of tensors and/or numbers (NaN propagates, as in numpy)."""
    if isinstance(a, Tensor):
        return torch.maximum(a, b) if isinstance(b, Tensor) else torch.clamp_min(a, b)
    if isinstance(b, Tensor):
        return torch.clamp_min(b, a)
    return max(a, b)


def _minimum(a, b):
    """``np.minimum`` of tensors and/or numbers (NaN propagates, as in numpy)."""
    if isinstance(a, Tensor):
        return torch.minimum(a, b) if isinstance(b, Tensor) else torch.clamp_max(a, b)
    if isinstance(b, Tensor):
        return torch.clamp_max(b, a)
    return min(a, b)


TORCH_AS_NUMPY = types.SimpleNamespace(
    sqrt=_elementwise(torch.sqrt, math.sqrt), sin=_elementwise(torch.sin, math.sin),
    cos=_elementwise(torch.cos, math.cos), arcsin=_elementwise(torch.asin, math.asin),
    arctan=_elementwise(torch.atan, math.atan), log1p=_elementwise(torch.log1p, math.log1p),
    abs=_elementwise(torch.abs, abs), maximum=_maximum, minimum=_minimum, inf=math.inf)
"""The numpy names the scalar-style functions call, on tensors (and on plain numbers)."""


def rebind(func, namespace: dict):
    """``func``'s code with ``namespace`` as its globals (a copy, the original untouched)."""
    clone = types.FunctionType(func.__code__, namespace, func.__name__, func.__defaults__,
                               func.__closure__)
    clone.__doc__, clone.__qualname__ = func.__doc__, f"torch.{func.__qualname__}"
    return clone


def _torch_namespace(module) -> dict:
    namespace = dict(vars(module))
    namespace["np"] = TORCH_AS_NUMPY
    return namespace


_DYNAMICS = _torch_namespace(dynamics)
for _name in (*physics._HELPERS, "_desired_attitude", "_govern_speed"):
    _DYNAMICS[_name] = rebind(getattr(dynamics, _name), _DYNAMICS)

rk4_substep = _DYNAMICS["_rk4_substep"]  # dynamics._rk4_substep on tensors
desired_attitude = _DYNAMICS["_desired_attitude"]  # eq. 19
govern_speed = _DYNAMICS["_govern_speed"]  # the speed limit max_speed
interval_overlap = rebind(coverage.interval_overlap, _torch_namespace(coverage))
repair_potential = rebind(reward.repair_potential, _torch_namespace(reward))


def device_of(name: str) -> torch.device:
    """The torch device ``name`` (validated by ``EnvConfig.validate``)."""
    return torch.device(name)


__all__ = ["DTYPES", "TORCH_AS_NUMPY", "desired_attitude", "device_of", "govern_speed",
           "interval_overlap", "rebind", "repair_potential", "rk4_substep"]
