"""Episode videos and the annotated rgb_array frame."""

import numpy as np
import pytest

import swarm_env
from swarm_env.envs import render
from swarm_env.evaluation.video import record_episode
from swarm_env.policies import CCCPolicy

imageio = pytest.importorskip("imageio.v2")

KWARGS = {"max_cycles": 24, "strikes": [(0.5, ["uav_15"])]}


@pytest.mark.parametrize("suffix, every", [(".mp4", 1), (".gif", 3)])
def test_record_episode_writes_one_frame_per_recorded_step(tmp_path, suffix, every):
    policy = CCCPolicy(swarm_env.make_config(**KWARGS))
    path = record_episode(policy, KWARGS, 3, tmp_path / f"episode{suffix}", size=128,
                          every=every)
    frames = imageio.mimread(path, memtest=False)
    assert len(frames) == len(range(0, 25, every))  # the reset frame plus 24 steps
    assert frames[0].shape[:2] == (128, 128)
    assert not np.array_equal(frames[0], frames[-1])  # time and the hole move on


def test_record_episode_rejects_bad_arguments(tmp_path):
    policy = CCCPolicy(swarm_env.make_config(**KWARGS))
    with pytest.raises(ValueError, match="mp4 or .gif"):
        record_episode(policy, KWARGS, 0, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="every"):
        record_episode(policy, KWARGS, 0, tmp_path / "x.gif", every=0)


def test_frame_marks_the_struck_slot_where_the_hole_is():
    env = swarm_env.parallel_env(render_mode="rgb_array", render_size=256, **KWARGS)
    env.reset(seed=0)
    for _ in range(8):
        env.step({})
    frame = env.render()
    g = env.geometry
    hole = int(np.flatnonzero(g.holes)[0])
    assert hole == 14  # uav_15's slot
    # the strike cross is drawn on the hole (which moves with the formation): dark pixels
    # inside the red square of that slot
    extent = env.config.spacing * 8
    centre = g.origin + env.unwrapped.engine.offsets.mean(axis=0)
    px = (g.slot_world[hole, :2] - centre) * 256 / extent + 128
    col, row = int(px[0]), int(255 - px[1])
    patch = frame[row - 6:row + 7, col - 6:col + 7]
    assert (patch == render.STRIKE).all(axis=-1).any()
    assert (patch == render.HOLE).all(axis=-1).any()
    # the caption is drawn at the top left
    assert (frame[2:14, 2:120] == render.TEXT).all(axis=-1).any()
