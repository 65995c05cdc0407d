"""hasel_ros: names resolve in a namespace, the recorder's QoS follows the publisher's
durability, and a parameter table declares values for every entry and takes integers
where a double is declared (issue 19, "Parameters")."""
import pytest

from hasel_ros import names


@pytest.mark.parametrize("name, ns, expected", [
    ("hasel/measurement", "/", "/hasel/measurement"),
    ("hasel/measurement", "/rig2", "/rig2/hasel/measurement"),
    ("hasel/measurement", "/lab/rig2/", "/lab/rig2/hasel/measurement"),
    ("/clock", "/rig2", "/clock"),
])
def test_absolute_resolves_like_a_node(name, ns, expected):
    assert names.absolute(name, ns) == expected


@pytest.mark.parametrize("bad", [("", "/"), ("~/x", "/"), ("hasel/x", "rig2")])
def test_absolute_rejects_what_it_cannot_resolve(bad):
    with pytest.raises(ValueError):
        names.absolute(*bad)


def test_every_graph_topic_is_relative_but_clock():
    for topic in names.TOPIC_TYPES:
        assert topic.startswith("/") == (topic == names.CLOCK), topic
    for service in names.SERVICE_TYPES:
        assert not service.startswith("/")
    assert names.DEFAULT_TOPICS["/hasel/measurement"] == "hasel_interfaces/msg/RigMeasurement"
    assert names.CLOCK not in names.DEFAULT_RECORDED


def test_resolve_topics_takes_relative_and_default_absolute_names():
    got = names.resolve_topics(["hasel/measurement", "/hasel/output/status",
                                "/other/x=std_msgs/msg/Bool"])
    assert got == {"hasel/measurement": "hasel_interfaces/msg/RigMeasurement",
                   "/hasel/output/status": "hasel_interfaces/msg/OutputStatus",
                   "/other/x": "std_msgs/msg/Bool"}
    for bad in (["hasel/unknown"], ["/rig2/hasel/measurement"], ["x=Bool"], ["~/x=a/msg/B"]):
        with pytest.raises(ValueError):
            names.resolve_topics(bad)


# ------------------------------------------------------------------ rclpy parts
rclpy = pytest.importorskip("rclpy")

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)


def test_recorder_qos_has_the_publishers_durability():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from hasel_ros import qos

    for ns, prefix in (("/", "/"), ("/rig2", "/rig2/")):
        status = qos.recorder_qos(prefix + names.OUTPUT_STATUS, 1000, ns)
        assert status.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert status.depth == 1000 and status.reliability == ReliabilityPolicy.RELIABLE
        meas = qos.recorder_qos(prefix + names.MEASUREMENT, 50, ns)
        assert meas.durability == DurabilityPolicy.VOLATILE and meas.depth == 50
    assert qos.recorder_qos("/elsewhere/x", 5).durability == DurabilityPolicy.VOLATILE
    # each pair is compatible: a reliable subscriber needs a reliable publisher
    for topic, pair in qos.PAIRS.items():
        if pair.sub.reliability == ReliabilityPolicy.RELIABLE:
            assert pair.pub.reliability == ReliabilityPolicy.RELIABLE, topic
        if pair.sub.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            assert pair.pub.durability == DurabilityPolicy.TRANSIENT_LOCAL, topic


TABLE = {
    "gain": (10.0, "a double", (0.0, 1e6), False),
    "ro_gain": (2.0, "a read-only double", (0.0, 1e6), True),
    "weights": ([0.5, 1.0], "a double array", None, False),
    "count": (3, "an int", (1, 10), False),
    "entries": (list, "a string array, empty by default", None, True),
    "more": ([], "another string array", None, True),
    "name": ("x", "a string", None, True),
}


@pytest.fixture
def node_with(request):
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    made = []

    def make(overrides=()):
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        n = Node(f"params_{len(made)}", context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides])
        made.append(n)
        return n
    yield make
    for n in made:
        n.destroy_node()
    ctx.try_shutdown()


def test_declare_table_gives_every_parameter_a_value(node_with):
    from rcl_interfaces.msg import ParameterType

    from hasel_ros.params import declare_table

    node = node_with()
    values = declare_table(node, TABLE)
    assert values == {"gain": 10.0, "ro_gain": 2.0, "weights": [0.5, 1.0], "count": 3,
                      "entries": [], "more": [], "name": "x"}
    # what `ros2 param dump` asks: every value is set (no PARAMETER_NOT_SET)
    for p in node.get_parameters(list(TABLE)):
        assert p.get_parameter_value().type != ParameterType.PARAMETER_NOT_SET, p.name
    assert node.describe_parameter("entries").type == ParameterType.PARAMETER_STRING_ARRAY


def test_integers_are_taken_where_a_double_is_declared(node_with):
    from rclpy.parameter import Parameter

    from hasel_ros.params import declare_table

    node = node_with([("gain", 12000), ("ro_gain", 3), ("weights", [1, 11]),
                      ("entries", ["a", "b"])])
    values = declare_table(node, TABLE)
    assert values["gain"] == 12000.0 and isinstance(values["gain"], float)
    assert values["ro_gain"] == 3.0 and isinstance(values["ro_gain"], float)
    assert values["weights"] == [1.0, 11.0]
    assert values["entries"] == ["a", "b"]
    # at run time (ros2 param set ... gain 7)
    result = node.set_parameters([Parameter("gain", value=7)])[0]
    assert result.successful, result.reason
    assert node.get_parameter("gain").value == 7.0
    assert isinstance(node.get_parameter("gain").value, float)
    # the type and range checks still hold
    assert not node.set_parameters([Parameter("gain", value="seven")])[0].successful
    assert not node.set_parameters([Parameter("gain", value=-1)])[0].successful
    assert not node.set_parameters([Parameter("count", value=2.0)])[0].successful


def test_companion_takes_the_remaps_but_not_the_node_name():
    from hasel_ros.companion import companion_cli_args
    argv = ["hasel_controller", "--ros-args", "-r", "__node:=ctl2", "-r", "__ns:=/rig2",
            "--remap", "hasel/state_estimate:=est2", "-p", "rate_hz:=250.0",
            "-r", "hasel_controller:__name:=x", "--", "--ros-args", "-r", "a:=b"]
    assert companion_cli_args(argv) == ["--ros-args", "-r", "__ns:=/rig2", "-r",
                                        "hasel/state_estimate:=est2", "-r", "a:=b"]
    assert companion_cli_args(["prog"]) == []
    assert companion_cli_args(None) == []


def test_model_parameters_refuse_a_file_of_another_n(tmp_path):
    from hasel_model import HaselParameters
    from hasel_ros.model_params import ModelParametersError, load_parameters

    path = tmp_path / "n3.yaml"
    HaselParameters.default(3).save_yaml(path)
    assert load_parameters(3, str(path)).n == 3
    assert load_parameters(5).n == 5
    with pytest.raises(ModelParametersError, match=r"has n = 3 subsystems, but n_subsystems = 4"):
        load_parameters(4, str(path))
    with pytest.raises(ModelParametersError, match="cannot be loaded"):
        load_parameters(4, str(tmp_path / "missing.yaml"))
