"""Every node's status on diagnostics (issue 26, item 4): the one message builder
(hasel_ros.diagnostics) and the report each kind of node makes from its cores' state,
with its level (no ROS graph: the builders and the reports are plain functions)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from hasel_ros import names, qos
from hasel_ros.diagnostics import (
    ERROR,
    OK,
    STALE,
    WARN,
    RateMeter,
    Report,
    array_message,
    format_value,
    status_message,
    worst,
)


def test_reports_become_one_array_of_named_statuses_with_text_values():
    from builtin_interfaces.msg import Time

    r = Report("model monitor", WARN, "model mismatch: NIS", {
        "nis_mean": 1.23456789, "armed": True, "samples": 3, "text": "x", "none": math.nan})
    msg = array_message(Time(sec=12, nanosec=5), "hasel_estimator",
                        [r, Report("filter", OK, "fine")], hardware_id="rig1")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 5)
    first, second = msg.status
    assert first.level == DiagnosticStatus.WARN and second.level == DiagnosticStatus.OK
    assert first.name == "hasel_estimator: model monitor" and second.name == "hasel_estimator: filter"
    assert first.message == "model mismatch: NIS" and first.hardware_id == "rig1"
    assert {kv.key: kv.value for kv in first.values} == {
        "nis_mean": "1.23457", "armed": "true", "samples": "3", "text": "x", "none": "nan"}
    assert second.values == []
    assert status_message("n", Report("t", ERROR, "")).level == DiagnosticStatus.ERROR
    assert status_message("n", Report("t", STALE, "")).level == DiagnosticStatus.STALE


def test_a_level_outside_the_four_is_refused_by_name():
    with pytest.raises(ValueError, match=r"got 7 in 'odd'"):
        status_message("n", Report("odd", 7, ""))


def test_values_levels_and_rate():
    assert format_value(False) == "false" and format_value(2.5e-7) == "2.5e-07"
    assert format_value(math.inf) == "inf" and format_value("a b") == "a b"
    assert worst([OK, ERROR, WARN]) == ERROR and worst([]) == OK
    clock = iter([10.0, 12.0, 12.0])
    meter = RateMeter(now=lambda: next(clock))
    assert math.isnan(meter.rate(5))
    assert meter.rate(105) == pytest.approx(50.0)
    assert math.isnan(meter.rate(200))          # no time passed


def test_the_topic_is_relative_and_has_its_qos_pair():
    assert names.DIAGNOSTICS == "diagnostics"
    assert names.absolute(names.DIAGNOSTICS) == "/diagnostics"
    assert names.absolute(names.DIAGNOSTICS, "/rig2") == "/rig2/diagnostics"
    assert names.TOPIC_TYPES[names.DIAGNOSTICS] == "diagnostic_msgs/msg/DiagnosticArray"
    assert names.DIAGNOSTICS in names.DEFAULT_RECORDED      # a bag shows the warnings
    assert qos.PAIRS[names.DIAGNOSTICS] is qos.DIAGNOSTICS


def test_output_report_follows_the_guard():
    from hasel_driver.nodes.output_diagnostics import output_report, output_status_message
    from hasel_driver.safety import OutputGuard

    g = OutputGuard()
    r = output_report(g.status(), {"link_up": True})
    assert (r.task, r.level, r.message) == ("output", OK, "disarmed")
    assert r.values["armed"] is False and r.values["link_up"] is True
    assert r.values["voltage_limit_v"] == g.status().voltage_limit_v
    assert output_report(g.status(), {"link_up": False}).level == WARN
    ok, _ = g.arm(0.0)
    assert ok and output_report(g.status()).message.startswith("armed")
    g.fault("backend: no answer")
    r = output_report(g.status())
    assert r.level == ERROR and "backend: no answer" in r.message and r.values["fault"]
    g.estop()
    assert output_report(g.status()).message.startswith("e-stop latched")
    msg = output_status_message(g.status(), 12.0)
    assert msg.estop_latched and msg.output_voltage_v == 12.0


def _writer(received=10, written=10, failure=None):
    return SimpleNamespace(stats=SimpleNamespace(received={"/a": received},
                                                 written={"/a": written}, max_queue=3),
                           dropped=received - written, failure=failure)


def test_recorder_report_levels():
    from hasel_bringup.nodes.recorder_diagnostics import recorder_report
    from hasel_bringup.sequence_gaps import SequenceGaps

    gaps = SequenceGaps(["/a"])
    r = recorder_report(_writer(), gaps, [], RateMeter(), batched=True)
    assert r.level == OK and r.values["written"] == 10 and r.values["lost"] == 0
    assert recorder_report(_writer(), gaps, ["/hasel/measurement"], RateMeter(), True).level == WARN
    assert recorder_report(_writer(12, 10), gaps, [], RateMeter(), True).values["dropped"] == 2
    gaps.see("/a", 1)
    gaps.see("/a", 5)                           # three lost between them
    lost = recorder_report(_writer(), gaps, [], RateMeter(), True)
    assert lost.level == WARN and lost.values["lost"] == 3
    bad = recorder_report(_writer(failure="ENOSPC: disk full"), gaps, [], RateMeter(), False)
    assert bad.level == ERROR and "ENOSPC" in bad.message


def test_controller_report_levels_and_counts():
    from hasel_control.nodes.controller_messages import ControllerDiagnostics
    from hasel_control.supervisor import Supervisor

    sup = Supervisor()
    ctl = SimpleNamespace(target=SimpleNamespace(tip_m=0.02), integral_state=[1e-9, 2e-9])
    diag = ControllerDiagnostics()
    d = sup.decide(0.0, True)                       # no estimate yet: stale
    diag.command(d, None, 0.0)
    (r,) = diag.report(sup, ctl, 0)
    assert r.level == WARN and "entered stale" in r.message and r.values["mode"] == "stale"
    assert r.values["setpoint_m"] == 0.02 and r.values["stale_episodes"] == 1
    assert r.values["integral_state_c"] == "[1e-09, 2e-09]"
    sup.estimate(0.01)
    d = sup.decide(0.01, True)
    assert d.mode == "running"
    sat = SimpleNamespace(saturated=True, error_m=1e-3)
    for _ in range(3):
        diag.command(d, sat, 10e3)
    (r,) = diag.report(sup, ctl, 2)
    assert r.level == WARN and "all 3 commands saturated" in r.message
    assert r.values["commands_since_last"] == 3 and r.values["rejected_estimates"] == 2
    diag.command(d, SimpleNamespace(saturated=False, error_m=0.0), 5e3)
    (r,) = diag.report(sup, ctl, 2)
    assert r.level == OK and r.message == "running" and r.values["saturated"] is False
