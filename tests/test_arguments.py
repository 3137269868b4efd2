"""ROS command-line parsing, parameter files and parameter checks; every bad input is a UsageError."""

import pytest

from swarm_msgs_py.runtime import ParameterDescriptor, ParameterSpec, UsageError, parse_ros_arguments
from swarm_msgs_py.runtime.arguments import resolve_topic
from swarm_msgs_py.runtime.parameters import coerce


def test_parameters_are_yaml_values_and_later_ones_win(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text(
        "simulator:\n  ros__parameters:\n    rate_hz: 30.0\n    scenario: easy\n"
        "/**:\n  ros__parameters:\n    boids:\n      separation_radius: 25\n"
    )
    args = parse_ros_arguments(
        [
            "extra",
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            "rate_hz:=60",
            "-p",
            "flag:=true",
            "-p",
            "name:=hard",
            "-p",
            "xs:=[1.5, 2]",
            "--",
            "tail",
        ]
    )
    assert args.user_args == ["extra", "tail"]
    got = {k: v.value for k, v in args.overrides_for("simulator", "/").items()}
    assert got == {
        "rate_hz": 60,
        "scenario": "easy",
        "boids.separation_radius": 25,
        "flag": True,
        "name": "hard",
        "xs": [1.5, 2],
    }
    other = {k: v.value for k, v in args.overrides_for("planner", "/").items()}
    assert "scenario" not in other and other["boids.separation_radius"] == 25


def test_node_and_namespace_remaps_and_topic_remaps():
    args = parse_ros_arguments(
        ["--ros-args", "-r", "__node:=sim2", "-r", "__ns:=/robot1", "-r", "/swarm/state:=/other/state"]
    )
    assert (args.node_name, args.namespace) == ("sim2", "/robot1")
    assert resolve_topic("/swarm/state", "sim2", "/robot1", args.remaps) == "/other/state"
    assert resolve_topic("chatter", "sim2", "/robot1", args.remaps) == "/robot1/chatter"
    assert resolve_topic("~/diag", "sim2", "/robot1", args.remaps) == "/robot1/sim2/diag"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--ros-args", "-p", "rate_hz"], "-p 'rate_hz' is invalid: expected NAME:=VALUE"),
        (["--ros-args", "-p", "9x:=1"], "parameter name '9x' is invalid"),
        (["--ros-args", "-r", "__node:=bad name"], "node name 'bad name' is invalid"),
        (["--ros-args", "-r", "__ns:=relative"], "namespace 'relative' is invalid"),
        (["--ros-args", "-r", "a b:=c"], "expected __node:=NAME, __ns:=/NS or TOPIC:=TOPIC"),
        (["--ros-args", "--params-file", "/no/such/file.yaml"], "no such file"),
        (["--ros-args", "--log-level", "loud"], "invalid choice: 'loud'"),
        (["--ros-args", "--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_arguments_are_one_line_usage_errors(argv, message):
    with pytest.raises(UsageError) as info:
        parse_ros_arguments(argv)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("rate_hz: [unclosed\n", "not valid YAML at line"),
        ("- a\n- b\n", "expected a mapping of node names"),
        ("simulator:\n  parameters:\n    a: 1\n", "entry 'simulator' must contain a 'ros__parameters' mapping"),
    ],
)
def test_malformed_params_files_are_usage_errors(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(UsageError, match=message):
        parse_ros_arguments(["--ros-args", "--params-file", str(path)])


RATE = ParameterSpec("rate_hz", 60.0, ParameterDescriptor("tick rate", from_value=1.0, to_value=1000.0))
SCENARIO = ParameterSpec("scenario", "hard", ParameterDescriptor(choices=("easy", "medium", "hard")))
BEARING = ParameterSpec("start_bearing_deg", None, ParameterDescriptor(from_value=-90, to_value=90), float)


def test_parameter_values_are_typed_and_ranged():
    assert coerce(RATE, 60, "sim") == 60.0 and isinstance(coerce(RATE, 60, "sim"), float)
    assert coerce(SCENARIO, "easy", "sim") == "easy"
    assert coerce(BEARING, None, "sim") is None
    assert coerce(BEARING, 45, "sim") == 45.0


@pytest.mark.parametrize(
    ("spec", "value", "message"),
    [
        (RATE, "fast", "parameter 'rate_hz' of node 'sim' = 'fast' is invalid: expected a float in [1, 1000]"),
        (RATE, 0.5, "expected a float in [1, 1000]"),
        (RATE, True, "expected a float in [1, 1000]"),
        (RATE, float("nan"), "expected a float in [1, 1000]"),
        (SCENARIO, "insane", "= 'insane' is invalid: expected one of easy, medium, hard"),
        (BEARING, 120, "expected a float in [-90, 90]"),
    ],
)
def test_bad_parameter_values_name_the_value_and_the_accepted_range(spec, value, message):
    with pytest.raises(UsageError) as info:
        coerce(spec, value, "sim")
    assert message in str(info.value)


def test_a_mistyped_parameter_is_refused_when_the_node_declares_its_set(domain_id):
    from swarm_msgs_py.runtime import Context, Node
    from swarm_msgs_py.runtime.discovery import DiscoveryConfig

    specs = [ParameterSpec("rollouts", 300, ParameterDescriptor("rollouts")), ParameterSpec("mode", "paper")]
    ctx = Context(args=["--ros-args", "-p", "rolouts:=50"], discovery=DiscoveryConfig(domain_id, "LOCALHOST", ()))
    try:
        node = Node("planner", context=ctx)
        with pytest.raises(UsageError, match=r"unknown parameter 'rolouts' \(from command line\).*mode, rollouts"):
            node.declare_parameters(specs)
        assert node.parameter_specs().keys() == {"use_sim_time", "rollouts", "mode"}
    finally:
        ctx.shutdown()
