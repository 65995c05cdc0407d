"""The sim node's lock-step run: :func:`hasel_sim.schedule.lockstep_session` wired to
the node's publishers, startup conditions, tick and re-send (``real_time_factor = 0``)."""
from __future__ import annotations

from hasel_ros import names

from .. import schedule as sch


def run_lockstep(node, executor) -> None:
    """Advance the sim node as fast as the controller answers
    (:func:`hasel_sim.schedule.lockstep_session`)."""
    # keyed by the resolved names; an entry may be relative (resolved in our namespace)
    pubs = {p.topic_name: p for p in (node.pub_meas, node.pub_truth, node.pub_status,
                                      node.pub_clock)}
    wanted = sch.parse_startup_subscribers(node.p["startup_subscribers"], pubs, lambda t: (
        names.absolute(t, node.get_namespace())))
    log = node.get_logger()
    sch.lockstep_session(
        sch.LockstepScheduler(node.period_s, node.p["lockstep_period_s"],
                          node.p["lockstep_timeout_s"], node.p["duration_s"],
                          node.p["lockstep_resend_s"]),
        missing=lambda: sch.startup_missing(   # matched: an earlier answer to t = 0 is lost
            node.sub_cmd.get_publisher_count() > 0,
            {t: pub.get_subscription_count() for t, pub in pubs.items()}, wanted,
            node.ready_flags),
        spin_once=lambda timeout_s: executor.spin_once(timeout_sec=timeout_s),
        wait_s=node.p["startup_wait_s"], settle_s=node.p["startup_settle_s"],
        tick=node.tick, last_stamp=lambda: node._last_cmd_stamp_s,
        command_count=lambda: node._cmd_count, sim_time=lambda: node.rig.time_s,
        ok=node.context.ok, info=log.info, warn=log.warning, resend=node.publish_sample)

