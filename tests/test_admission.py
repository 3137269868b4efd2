"""What a node admits from the domain (swarm_sim.admission): states and model outputs that fit the episode
pass, everything else is dropped and counted by cause, and nothing raises."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_models.outputs import estimate_of, forecast_of
from swarm_msgs_py.convert import (
    STAMP_LIMIT_NS,
    EllipseSeries,
    MalformedMessageError,
    SwarmEstimate,
    WorldArrays,
    header,
    pack_ellipse_forecast,
    pack_world_state,
)
from swarm_sim.admission import MAX_TICK, MAX_TICK_JUMP, EpisodeAdmission
from swarm_sim.scenario import tick_stamp_ns


def state(tick: int, defenders: int = 5, stamp_ns: int | None = None, value: float = 1.0):
    pos = np.full((defenders, 2), value)
    stamp = tick_stamp_ns(tick) if stamp_ns is None else stamp_ns
    world = WorldArrays(0, 0, pos, pos, np.zeros(2), np.zeros(2), np.ones(2), 10.0, 6.0)
    msg = pack_world_state(world._replace(tick=0))
    msg.tick = tick
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
    return msg


def estimate(tick: int, names=("separation_radius",), values=(30.0,), waypoints=((1.0, 2.0),)):
    wps = np.array(waypoints, dtype=float).reshape(-1, 2)
    return SwarmEstimate(
        header=header(tick_stamp_ns(min(tick, MAX_TICK))),
        source_tick=tick,
        parameter_names=list(names),
        parameter_values=list(values),
        waypoint_x=wps[:, 0].tolist(),
        waypoint_y=wps[:, 1].tolist(),
        current_waypoint=0,
        iteration=1,
        fit_error=0.0,
    )


def test_states_that_move_forward_in_one_swarm_are_admitted():
    episode = EpisodeAdmission()
    ticks = [w.tick for w in (episode.admit_state(state(t), 0.0) for t in (5, 6, 9, 9 + MAX_TICK_JUMP)) if w]
    assert ticks == [5, 6, 9, 9 + MAX_TICK_JUMP] and not episode.dropped


@pytest.mark.parametrize(
    ("second", "cause"),
    [
        (state(10), "not_newer"),
        (state(3), "not_newer"),
        (state(11, defenders=6), "swarm_size"),
        (state(10**12), "stamp"),
        (state(11, stamp_ns=tick_stamp_ns(12)), "stamp"),
        (state(11, value=float("nan")), "non_finite"),
        (state(11, defenders=200_001), "too_large"),
    ],
    ids=["equal tick", "older tick", "other swarm size", "tick beyond Time", "stamp of another tick", "NaN", "huge"],
)
def test_a_state_that_does_not_fit_the_episode_is_dropped_by_cause(second, cause):
    episode = EpisodeAdmission()
    assert episode.admit_state(state(10), 0.0) is not None
    assert episode.admit_state(second, 0.01) is None
    assert episode.counts() == {"states_dropped": 1, "model_dropped": 0, f"dropped.state.{cause}": 1}
    assert episode.admit_state(state(11), 0.02).tick == 11  # the episode goes on from where it was


def test_arrays_of_unequal_length_are_dropped():
    episode = EpisodeAdmission()
    msg = state(1)
    msg.defender_vx = msg.defender_vx[:-1]
    assert episode.admit_state(msg, 0.0) is None and episode.dropped == {"state.lengths": 1}


def test_forged_far_future_ticks_change_nothing_while_the_simulator_publishes_but_a_stopped_node_goes_on():
    episode = EpisodeAdmission()
    episode.admit_state(state(100), 0.0)
    for k in range(1, 50):  # a forger's stream of far-future ticks between the simulator's ticks
        assert episode.admit_state(state(100 + 50 * MAX_TICK_JUMP + k), 0.001 * k) is None
    assert episode.admit_state(state(101), 0.05).tick == 101  # the simulator's next tick still counts
    assert episode.admit_state(state(5000), 0.9) is None  # too far while the stream is live ...
    assert episode.admit_state(state(5000), 20.0).tick == 5000  # ... but after 20 s stopped, the newest counts
    assert episode.dropped == {"state.tick_jump": 50}


def test_model_outputs_must_come_after_a_state_move_forward_and_not_run_ahead():
    episode = EpisodeAdmission()
    assert episode.admit_output(estimate_of, estimate(3), 0.0) is None  # no state yet
    episode.admit_state(state(100), 0.0)
    assert episode.admit_output(estimate_of, estimate(98), 0.0)["tick"] == 98
    assert episode.admit_output(estimate_of, estimate(98), 0.05)["tick"] == 98  # DSS's next iteration
    assert episode.admit_output(estimate_of, estimate(97), 0.1) is None
    assert episode.admit_output(estimate_of, estimate(100 + 2 * MAX_TICK_JUMP), 0.2) is None
    assert episode.admit_output(estimate_of, estimate(10**12), 0.3) is None
    assert episode.dropped == {"model.no_state": 2, "model.not_newer": 1, "model.stamp": 1}


@pytest.mark.parametrize(
    ("kwargs", "cause"),
    [
        ({"names": ("separation_radius", "x")}, "lengths"),
        ({"names": ("no_such_parameter",)}, "invalid"),
        ({"names": ("separation_radius", "separation_radius"), "values": (1.0, 2.0)}, "invalid"),
        ({"values": (-1.0,)}, "invalid"),
        ({"values": (1e300,)}, "invalid"),
        ({"values": (float("inf"),)}, "non_finite"),
        ({"waypoints": ()}, "invalid"),
        ({"waypoints": np.zeros((20_000, 2))}, "too_large"),
    ],
)
def test_an_estimate_the_rollouts_cannot_use_is_malformed(kwargs, cause):
    with pytest.raises(MalformedMessageError) as error:
        estimate_of(estimate(1, **kwargs))
    assert error.value.cause == cause


def test_a_forecast_longer_than_accepted_is_malformed():
    series = EllipseSeries(1, tick_stamp_ns(1), np.ones(5), np.ones((100_001, 5)))
    with pytest.raises(MalformedMessageError, match="at most 100000") as error:
        forecast_of(pack_ellipse_forecast(series))
    assert error.value.cause == "too_large"


def test_no_outbound_header_holds_a_stamp_time_cannot_represent():
    assert header(STAMP_LIMIT_NS - 1).stamp.sec == 2**31 - 1
    for bad in (STAMP_LIMIT_NS, -1):
        with pytest.raises(MalformedMessageError, match="cannot be represented"):
            header(bad)
    assert tick_stamp_ns(MAX_TICK) < STAMP_LIMIT_NS <= tick_stamp_ns(MAX_TICK + 1)
