"""Episode videos: one episode of any policy, rendered frame by frame, as MP4 or GIF.

:func:`record_episode` plays the episode through the project's episode runner with the
env's ``rgb_array`` renderer (time, holes, coverage and a legend in every frame; strikes
marked on the struck slots) and writes it with imageio: ``.mp4`` through imageio-ffmpeg,
which ships its own ffmpeg binary, or ``.gif`` (both in the ``plot`` extra).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from swarm_env.evaluation.runner import run_episode
from swarm_env.scenarios import get_scenario

VIDEO_SUFFIXES = (".mp4", ".gif")


def record_episode(policy, env_kwargs: Mapping, seed: int, path: str | Path, *,
                   fps: float = 10.0, size: int = 384, every: int = 1) -> Path:
    """Play one episode of ``parallel_env(**env_kwargs)`` with ``seed`` and write its frames
    to ``path`` (``.mp4`` or ``.gif``); every ``every``-th control step becomes a frame shown
    for ``1 / fps`` s (``fps = 10 / every`` is real time). Returns the path."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"video path must end in {' or '.join(VIDEO_SUFFIXES)}, got {path}")
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise ImportError("videos need imageio: pip install 'swarm-env[plot]'") from exc
    frames, count = [], [0]

    def grab(env, rewards):
        if count[0] % every == 0:
            frames.append(env.render())
        count[0] += 1

    kwargs = {**env_kwargs, "render_mode": "rgb_array", "render_size": size}
    run_episode(policy, kwargs, seed, on_step=grab)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps, macro_block_size=1)
    return path


def record_scenario(policy, scenario: str, seed: int, path: str | Path,
                    env: Mapping | None = None, **options) -> Path:
    """:func:`record_episode` of the named ``scenario`` with ``seed`` (``env``: env
    arguments such as the grid)."""
    return record_episode(policy, get_scenario(scenario).env_kwargs(seed, **(env or {})),
                          seed, path, **options)


def method_video_path(path: str | Path, method: str) -> Path:
    """``run.mp4`` -> ``run_<method>.mp4``: one file per method of a comparison."""
    path = Path(path)
    return path.with_name(f"{path.stem}_{method}{path.suffix}")


__all__ = ["VIDEO_SUFFIXES", "method_video_path", "record_episode", "record_scenario"]
