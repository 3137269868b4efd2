"""numpy converters: exact round trip of a world snapshot, malformed messages rejected."""

import numpy as np
import pytest

from swarm_msgs_py.convert import MalformedMessageError, WorldArrays, pack_world_state, unpack_world_state
from swarm_msgs_py.runtime import deserialize, serialize


def _world(n: int, seed: int = 0) -> WorldArrays:
    rng = np.random.default_rng(seed)
    return WorldArrays(
        tick=1234,
        stamp_ns=20_566_666_666,
        defender_pos=rng.uniform(0, 1000, (n, 2)),
        defender_vel=rng.normal(size=(n, 2)),
        attacker_pos=np.array([4050.0, 500.0]),
        attacker_vel=np.array([-1.1, 0.0]),
        target=np.array([550.0, 500.0]),
        target_radius=10.0,
        capture_radius=6.0,
    )


@pytest.mark.parametrize("n", [0, 1, 240])
def test_world_state_round_trips_bit_for_bit(n):
    world = _world(n)
    back = unpack_world_state(deserialize(type(pack_world_state(world)), serialize(pack_world_state(world))))
    assert back.tick == world.tick and back.stamp_ns == world.stamp_ns
    for field in ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "target"):
        np.testing.assert_array_equal(getattr(back, field), getattr(world, field))
    assert back.defender_pos.shape == (n, 2)
    assert (back.target_radius, back.capture_radius) == (10.0, 6.0)


def test_unequal_defender_arrays_are_malformed():
    msg = pack_world_state(_world(3))
    msg.defender_vy = msg.defender_vy[:2]
    with pytest.raises(MalformedMessageError, match="lengths 3, 3, 3, 2"):
        unpack_world_state(msg)


@pytest.mark.parametrize("field", ["defender_x", "attacker_vx"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_values_are_malformed(field, bad):
    msg = pack_world_state(_world(3))
    if field == "defender_x":
        msg.defender_x[1] = bad
    else:
        msg.attacker_vx = bad
    with pytest.raises(MalformedMessageError, match="NaN or inf"):
        unpack_world_state(msg)
