"""Where the torch backend's arrays leave the device: host views and host copies.

On the CPU a tensor and a numpy array can share memory, so every host array the engine
hands out (``SwarmEngine.state``, ``.geometry``, ``.alive``, ...) is a *live view* of the
backend's tensor at no cost, exactly as with the numpy backends (writes to
``engine.state`` reach the simulation, and the geometry view is read-only). On a GPU a
host array is a copy: :meth:`HostAccess.host_view` copies a persistent tensor once per
change of the device arrays (a version counter the backend bumps whenever it writes
them) and marks the copy read-only, so that a write, which could not reach the device,
raises instead of being lost; temporaries (observations, rewards) are plain copies that
the caller owns. So a face that reads the geometry and the metrics of many swarms after a
step pays one transfer per array, not one per swarm.
"""

from __future__ import annotations

import numpy as np
import torch

from swarm_env.sim.backends.base import Accumulators
from swarm_env.sim.geometry import Geometry, read_only


class HostAccess:
    """Host views and copies of a torch backend's tensors (module docstring).

    The backend sets ``device``, ``geometry``, ``metrics`` and the set ``_persistent`` of
    the data pointers of its persistent tensors, and bumps ``_version`` after writing them.
    ``shares_memory`` (True on the CPU) selects live views; tests set it to False to run
    the GPU's copy path on the CPU.
    """

    _version = 0

    def _init_host(self) -> None:
        self.shares_memory = self.device.type == "cpu"
        self._host_cache: dict[tuple, tuple[int, np.ndarray]] = {}
        self._live_view = read_only(Geometry(*(self.to_host(x) for x in self.geometry))) \
            if self.shares_memory else None

    def to_host(self, x) -> np.ndarray:
        """``x`` in host memory: a view on the CPU, a copy from a GPU (numpy passes)."""
        if not isinstance(x, torch.Tensor):
            return np.asarray(x)
        return x.detach().cpu().numpy()

    def host_view(self, x) -> np.ndarray:
        """A persistent tensor ``x`` for host readers: on the CPU the live, writable view;
        on a GPU a read-only copy, taken again only after the device arrays changed."""
        if not isinstance(x, torch.Tensor):
            return x
        if self.shares_memory:
            return self.to_host(x)
        if x.data_ptr() not in self._persistent:  # a temporary: its address may be reused
            return self._read_only(self.to_host(x))
        key = (x.data_ptr(), tuple(x.shape), x.stride(), x.dtype)
        hit = self._host_cache.get(key)
        if hit is None or hit[0] != self._version:
            hit = (self._version, self._read_only(self.to_host(x)))
            self._host_cache[key] = hit
        return hit[1]

    @staticmethod
    def _read_only(arr: np.ndarray) -> np.ndarray:
        arr = arr.view()
        arr.flags.writeable = False
        return arr

    @property
    def view(self) -> Geometry:
        """Read-only host geometry: live views on the CPU, copies when stale on a GPU."""
        if self.shares_memory and self._live_view is not None:
            return self._live_view
        return Geometry(*(self.host_view(x) for x in self.geometry))

    def host_metrics(self) -> Accumulators:
        """The accumulators as host arrays (see :meth:`host_view`)."""
        return Accumulators(*(self.host_view(x) for x in self.metrics))


__all__ = ["HostAccess"]
