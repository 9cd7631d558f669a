"""The torch backend: the step as tensor operations on a CPU or a GPU (``backend="torch"``).

:mod:`.backend` (:class:`TorchBackend`), :mod:`.step` (the functional, compilable
stages), :mod:`.geometry` and :mod:`.outputs` (the reference's geometry, observations and
rewards on tensors), :mod:`.ops` (``dynamics.py``'s scalar-style code run on tensors) and
:mod:`.host` (host views and copies). Importing this package imports torch; the registry
of :mod:`swarm_env.sim.backends` does so only when a config asks for ``backend="torch"``.
"""

from swarm_env.sim.backends.torch.backend import TorchBackend

__all__ = ["TorchBackend"]
