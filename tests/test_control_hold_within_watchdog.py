"""The controller's hold never outlives the output stage's watchdog (issue 27,
docs/control.md "Safety contract"): a holding controller keeps commanding, so the
watchdog does not see it; the hold itself must be no longer than what the watchdog lets
a dead command source's last voltage stand. Checked on every home of the two values:
the cores' defaults, the nodes' parameter tables, the params files, the graph YAMLs."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hasel_control.nodes.controller_params import PARAMETERS as CONTROLLER_PARAMETERS
from hasel_control.supervisor import SupervisorConfig
from hasel_driver.nodes.output_params import GUARD_PARAMETERS
from hasel_driver.safety import GuardConfig

REPO = Path(__file__).resolve().parents[1]


def _ros_params(path: Path) -> dict:
    data = yaml.safe_load(path.read_text())
    (section,) = data.values()
    return section["ros__parameters"]


def test_defaults_hold_within_the_watchdog():
    hold = SupervisorConfig().stale_hold_s
    assert hold > 0.0, "a hold is what rides through a stall"
    assert hold <= GuardConfig().watchdog_timeout_s
    assert CONTROLLER_PARAMETERS["stale_hold_s"][0] == hold
    assert hold <= GUARD_PARAMETERS["watchdog_timeout_s"][0]
    # the ramp is finite and ends: from the voltage limit within 10 x the hold
    limit = CONTROLLER_PARAMETERS["voltage_limit_v"][0]
    assert limit / SupervisorConfig().stale_ramp_v_per_s <= 10 * hold


@pytest.mark.parametrize("output_params", ["hasel_driver/config/driver.yaml",
                                           "hasel_sim/config/sim.yaml"])
def test_params_files_hold_within_the_watchdog(output_params):
    hold = _ros_params(REPO / "hasel_control/config/controller.yaml")["stale_hold_s"]
    assert hold <= _ros_params(REPO / output_params)["watchdog_timeout_s"]


@pytest.mark.parametrize("graph", sorted(p.name for p in
                                         (REPO / "hasel_bringup/config").glob("*_graph*.yaml")))
def test_graphs_hold_within_the_watchdog(graph):
    data = yaml.safe_load((REPO / "hasel_bringup/config" / graph).read_text())
    ctl_file = _ros_params(REPO / "hasel_control/config/controller.yaml")
    hold, watchdog = None, None
    for node in data["nodes"]:
        params = node.get("params") or {}
        if node["exe"] == "hasel_controller":
            hold = params.get("stale_hold_s", ctl_file["stale_hold_s"])
        if node["exe"] in ("hasel_sim", "hasel_driver"):
            own = {"hasel_sim": "hasel_sim/config/sim.yaml",
                   "hasel_driver": "hasel_driver/config/driver.yaml"}[node["exe"]]
            watchdog = params.get("watchdog_timeout_s",
                                  _ros_params(REPO / own)["watchdog_timeout_s"])
    assert hold is not None and watchdog is not None, graph
    assert hold <= watchdog, (graph, hold, watchdog)
