"""The numpy backend: the readable, vectorised reference the other backends are tested
against (:mod:`.backend`)."""

from swarm_env.sim.backends.numpy.backend import NumpyBackend

__all__ = ["NumpyBackend"]
