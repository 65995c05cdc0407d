"""System test of the lock-step startup gate on the recorder's ready flag.

The recorder publishes ``/hasel/recorder/ready`` (std_msgs/Bool, transient
local) true once each of its ``require_publishers`` subscriptions has a
matched publisher; the sim (``startup_ready_topics``) starts sim time only
then. Here the sim's own subscriber-count gate is switched off and the
recorder is started seconds *after* the sim and the command source, the
worst case of a slow discovery: the bag must still hold every measurement
from t = 0 and every command. Without a recorder the sim gives up after
``startup_wait_s``, says what it missed and runs anyway.
"""
from __future__ import annotations

import re
import time

from graph_helpers import (
    count_from_output,
    dump_logs,
    open_loop_player,
    open_loop_runner,
    read_bag,
    sim_time_node,
    spin_until_done,
)
from ros_helpers import ros_context

DURATION_S = 0.5
LATE_S = 3.0          # the recorder starts this long after the sim (> settle 1 s)


def _sim_without_subscriber_gate(runner):
    for n in runner.graph.nodes:
        if n.name == "sim":
            n.params.pop("startup_subscribers", None)


def test_sim_waits_for_a_late_recorder(tmp_path, ros_env, ros_domain):
    runner = open_loop_runner(tmp_path, ros_env, overrides=[f"sim.duration_s={DURATION_S}"])
    _sim_without_subscriber_gate(runner)
    try:
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "player") as (node, ex):
            sent = open_loop_player(node, lambda t: 5000.0 if t >= 0.1 else 0.0)
            runner.start(only=["sim"])
            t_late = time.monotonic() + LATE_S
            while time.monotonic() < t_late:
                ex.spin_once(timeout_sec=0.05)
            assert not sent, "the sim started sim time without the recorder"
            runner.start(only=["recorder"])
            why = spin_until_done(runner, ex, 120.0)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        codes = runner.stop()
    assert all(rc == 0 for rc in codes.values()), f"{codes}\n{dump_logs(runner)}"
    rec_out, sim_out = runner.output("recorder"), runner.output("sim")
    # every message from t = 0 on is in the bag
    bag = read_bag(runner.bag_path())
    n_meas = count_from_output(sim_out, r"after (\d+) measurements")
    assert n_meas == round(DURATION_S * 200) + 1
    assert len(bag["/hasel/measurement"]) == n_meas
    assert len(bag["/hasel/sim/ground_truth"]) == n_meas
    first = bag["/hasel/measurement"][0][1].header.stamp
    assert (first.sec, first.nanosec) == (0, 0)
    assert len(bag["/hasel/voltage_command"]) == len(sent) == round(DURATION_S / 0.01) + 1
    # because the sim waited for the recorder's flag
    assert any("recorder: MATCHED 4 required topic(s)" in line for line in rec_out)
    waited = float(next(line for line in sim_out if "graph matched after" in line)
                   .split("graph matched after ")[1].split(" s")[0])
    assert waited >= LATE_S - 0.5, waited


def test_sim_gives_up_waiting_and_says_why(tmp_path, ros_env, ros_domain):
    runner = open_loop_runner(tmp_path, ros_env, overrides=["sim.duration_s=0.1",
                                                            "sim.startup_wait_s=1.0"])
    _sim_without_subscriber_gate(runner)
    try:
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "player") as (node, ex):
            open_loop_player(node, lambda t: 0.0)
            runner.start(only=["sim"])          # no recorder at all
            why = spin_until_done(runner, ex, 60.0)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        runner.stop()
    log = "\n".join(runner.output("sim"))
    assert re.search(r"after 1 s still missing: .*/hasel/recorder/ready = nothing received; "
                     r"starting anyway", log), log
    assert "lock-step done: 0.100 s sim" in log
