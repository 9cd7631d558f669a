"""The collision log: the env's collision events, each with what its two UAVs were doing."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import load_script

from swarm_env.evaluation.collisions import (
    ACTIVITIES,
    activities,
    collision_events,
    format_events,
    observes,
)
from swarm_env.policies.registry import make_policy


def test_activities_tell_a_repair_flight_from_the_formation():
    # slots 0-3; slot 3 left the target shape; slot 1 is a hole (its UAV is away from it)
    g = SimpleNamespace(alive=np.array([True, True, True, True, False]),
                        slot_of=np.array([0, 1, 3, 3, 2]),
                        target=np.array([True, True, True, False]),
                        holes=np.array([False, True, False, False]),
                        assigned=np.array([-1, -1, 1, -1, -1]))
    assert list(activities(g)) == ["formation", "off-slot", "repairing", "surplus", "dead"]
    assert set(activities(g)) - {"dead"} <= set(ACTIVITIES)


def test_a_surplus_uav_observes_its_old_neighbours_not_the_uavs_it_passes():
    """On a 1 x 3 row of slots 0-1-2, UAV 0 left slot 0 (surplus, still its slot) and flies
    past UAV 2 in slot 2: UAV 1, in slot 1, is in its observation, UAV 2 is not."""
    from swarm_env.sim.topology import grid_neighbours

    neighbours = grid_neighbours(1, 3)
    g = SimpleNamespace(slot_of=np.array([0, 1, 2]), owner=np.array([0, 1, 2]))
    assert observes(g, neighbours, 0, 1) and observes(g, neighbours, 1, 0)
    assert not observes(g, neighbours, 0, 2) and not observes(g, neighbours, 2, 0)


def test_the_log_finds_every_collision_event_the_env_counts():
    """Random actions make UAVs wander off their slots into each other (seed 10001 of
    ``single``: two events); the log has the env's count on every episode, each event a
    pair closer than safe_distance (1 m)."""
    report = collision_events(lambda config, seed: make_policy("random", config, seed),
                              ["single"], [10000, 10001])
    assert [e["collision_events"] for e in report["episodes"]] == [0, 2]
    assert all(e["logged"] == e["collision_events"] for e in report["episodes"])
    events = report["events"]
    assert len(events) == 2 and all(e["seed"] == 10001 for e in events)
    assert all(e["distance"] < 1.0 and e["uavs"][0] < e["uavs"][1] for e in events)
    assert report["kinds"] == {"off-slot + off-slot": 2}
    assert "2 collision events in 2 episodes (the env counted 2)" in format_events(report)


def test_cli_bad_input_exits_2_with_one_line(capsys, tmp_path):
    module = load_script("agents/collisions.py")
    for argv, message in [(["--model", str(tmp_path), "--method", "ccc"], "give one"),
                          (["--model", str(tmp_path)], "not a model"),
                          (["--method", "sb3"], "invalid choice")]:
        with pytest.raises(SystemExit) as exc:
            module.main(argv)
        assert exc.value.code == 2
        assert message in capsys.readouterr().err.strip().splitlines()[-1]
