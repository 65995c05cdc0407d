"""The sim node's decisions without ROS: time bases, catch-up timer, lock-step
scheduler, startup gate and the disturbance queue."""
import math

import numpy as np
import pytest

from hasel_sim.disturbances import DisturbanceError, DisturbanceQueue
from hasel_sim.schedule import (
    CatchUpTimer,
    LockstepScheduler,
    ScheduleError,
    TimeBase,
    lockstep_session,
    parse_startup_subscribers,
    shared_clock_warning,
    startup_missing,
    startup_text,
    validate_ready_topics,
    wait_for_startup,
)


# ---------------------------------------------------------------- time base
@pytest.mark.parametrize("rtf, publish, sim_time, stamps", [
    (1.0, False, False, False),      # plain real time, like the driver
    (1.0, True, False, True),
    (1.0, False, True, True),        # use_sim_time on the sim: it owns /clock (issue 19)
    (2.0, False, False, True),
    (0.0, False, False, True),       # lock-step
    (0.0, False, True, True),
])
def test_time_base_sim_stamps(rtf, publish, sim_time, stamps):
    tb = TimeBase(rtf, publish, sim_time)
    assert tb.sim_stamps is stamps
    assert tb.lockstep is (rtf == 0.0)
    assert ("/clock" in tb.describe()) is stamps


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, True, "1"])
def test_time_base_rejects_bad_factor(bad):
    with pytest.raises(ScheduleError, match="real_time_factor"):
        TimeBase(bad)


# ---------------------------------------------------------------- catch-up timer
def test_catchup_on_time_runs_one_tick_per_callback():
    t = CatchUpTimer(0.001, 20)
    runs = [t.due(10.0 + k * 0.001)[0] for k in range(100)]
    assert runs == [1] * 100 and t.ticks == 100 and t.overruns == 0


def test_catchup_late_callback_runs_every_due_tick():
    t = CatchUpTimer(0.001, 20)
    t.due(0.0)
    assert t.due(0.001) == (1, 0)
    # 7.5 periods late: the ticks due at 2..8 ms plus the 5 % early allowance -> 7
    assert t.due(0.0085) == (7, 0)
    assert t.ticks == 9
    # sim ticks keep the wall schedule: after the catch-up one tick per period again
    assert t.due(0.0095) == (1, 0)


def test_catchup_ticks_are_stamped_when_they_were_due():
    # a DAQ's sample clock: a late callback's ticks keep the period in their stamps
    t = CatchUpTimer(0.001, 20)
    t.due(5.0)
    assert t.scheduled_s(1) == [pytest.approx(5.0)]
    run, _ = t.due(5.0085)
    assert np.diff([5.0] + t.scheduled_s(run)) == pytest.approx([0.001] * run)
    run, skipped = t.due(5.3005)          # after a stall the skipped ticks leave a gap
    due = t.scheduled_s(run)
    assert skipped == 272 and due[0] == pytest.approx(5.281) and due[-1] == pytest.approx(5.3)


def test_catchup_beyond_max_skips_and_counts_overruns():
    t = CatchUpTimer(0.001, 20)
    t.due(0.0)
    run, skipped = t.due(0.3005)     # a 300 ms stall: 300 ticks due
    assert run == 20 and skipped == 280 and t.overruns == 280
    assert t.ticks == 301            # the schedule moved on: no ever-growing backlog
    assert t.due(0.3015) == (1, 0)


def test_catchup_early_callback_still_runs_a_tick():
    t = CatchUpTimer(0.01, 5)
    t.due(0.0)
    assert t.due(0.002)[0] == 1      # early: at least one tick per callback
    assert t.due(0.02)[0] == 1       # 2 due, 2 run: back on the schedule


def test_catchup_counts_every_tick_once_over_a_jittery_run():
    import random
    rng = random.Random(3)
    t = CatchUpTimer(0.001, 50)
    now, ran, skipped = 0.0, 0, 0
    for _ in range(5000):
        now += rng.choice([0.0009, 0.001, 0.0011, 0.004, 0.02])
        r, s = t.due(now)
        ran += r
        skipped += s
    assert t.ticks == ran + skipped
    # ran + skipped tracks the wall schedule within one tick (plus the early allowance)
    assert abs(t.ticks - (now - t.t0) / 0.001) <= 1.06
    assert skipped == t.overruns == 0        # 20 ms late < 50 ticks: nothing lost


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_catchup_rejects_bad_limit(bad):
    with pytest.raises(ScheduleError, match="max_catchup_ticks"):
        CatchUpTimer(0.001, bad)
    t = CatchUpTimer(0.001, 3)
    with pytest.raises(ScheduleError):
        t.max_catchup_ticks = bad


# ---------------------------------------------------------------- lock-step
def test_lockstep_first_step_is_the_t0_sample_then_whole_periods():
    s = LockstepScheduler(0.005, 0.01, 0.5)
    assert s.ticks_per_step == 2
    assert s.next_ticks() == 0
    assert [s.next_ticks() for _ in range(3)] == [2, 2, 2]
    assert LockstepScheduler(0.005, 0.001, 0.5).ticks_per_step == 1


def test_lockstep_answer_means_the_command_reacts_to_the_newest_sample():
    s = LockstepScheduler(0.005, 0.01, 0.5)
    assert s.answered(0.1, 0.1)
    assert s.answered(0.098, 0.1)            # within half a period (stamp rounding)
    assert not s.answered(0.09, 0.1)         # answers the previous sample
    assert not s.answered(-math.inf, 0.0)


def test_lockstep_runs_on_after_a_timeout_and_waits_again_when_commands_return():
    s = LockstepScheduler(0.005, 0.01, 0.2)
    assert s.wait_budget_s() == 0.2
    assert s.after_wait(True, 1) is None and s.waiting
    assert s.after_wait(False, 1) == "timed_out"
    assert not s.waiting and s.wait_budget_s() == 0.0
    assert s.after_wait(False, 1) is None        # still nobody
    assert s.after_wait(False, 2) == "back"      # a new (late) command: a source is back
    assert s.waiting and s.wait_budget_s() == 0.2
    assert "running on" in s.event_text("timed_out", 1.0) and "back" in s.event_text("back", 1.0)


def test_lockstep_duration():
    s = LockstepScheduler(0.005, 0.01, 0.2, duration_s=1.0)
    assert not s.finished(0.99) and s.finished(1.0 - 1e-12) and s.finished(1.2)
    assert not LockstepScheduler(0.005, 0.01, 0.2).finished(1e9)


@pytest.mark.parametrize("kw", [dict(period_s=0.0), dict(lockstep_period_s=-1.0),
                                dict(timeout_s=math.nan), dict(duration_s=-1.0)])
def test_lockstep_rejects_bad_values(kw):
    args = dict(period_s=0.005, lockstep_period_s=0.01, timeout_s=0.2) | kw
    with pytest.raises(ScheduleError, match=next(iter(kw))):
        LockstepScheduler(**args)


# ---------------------------------------------------------------- startup gate
def test_startup_subscribers_parse_and_refuse():
    topics = {"hasel/measurement", "/clock"}
    assert parse_startup_subscribers(["hasel/measurement=2", "/clock = 3"], topics) == {
        "hasel/measurement": 2, "/clock": 3}
    ns = {"/rig2/hasel/measurement"}
    assert parse_startup_subscribers(["hasel/measurement=1", "/rig2/hasel/measurement=2"], ns,
                                     resolve=lambda t: t if t[0] == "/" else "/rig2/" + t) == {
        "/rig2/hasel/measurement": 2}
    for bad in ["hasel/other=1", "hasel/measurement", "hasel/measurement=two", "=1"]:
        with pytest.raises(ScheduleError, match="topic=count"):
            parse_startup_subscribers([bad], topics)


def test_ready_topics_validated():
    assert validate_ready_topics([" hasel/recorder/ready ", ""]) == ["hasel/recorder/ready"]
    with pytest.raises(ScheduleError):
        validate_ready_topics(["a=b"])


def test_startup_missing_lists_each_unmet_condition():
    wanted = {"hasel/measurement": 2}
    assert startup_missing(True, {"hasel/measurement": 2}, wanted, {"r": True}) == []
    miss = startup_missing(False, {"hasel/measurement": 1}, wanted, {"r": None, "q": False})
    assert miss[0].startswith("voltage command")
    assert "hasel/measurement subscribers 1/2" in miss
    assert "r = nothing received" in miss and "q = False" in miss


# ---------------------------------------------------------------- disturbances
def test_disturbances_in_time_order_and_equal_times_in_arrival_order():
    q = DisturbanceQueue()
    q.push(2.0, 1e-4, 0.0)
    q.push(1.0, 2e-4, 0.0)
    q.push(1.0, 3e-4, 5.0)
    assert q.pop_due(0.5) == []
    due = q.pop_due(1.0)
    assert [(d.at_s, d.d_u_nm, d.d_a_v) for d in due] == [(1.0, 2e-4, 0.0), (1.0, 3e-4, 5.0)]
    assert len(q) == 1
    assert [d.d_u_nm for d in q.pop_due(10.0)] == [1e-4] and len(q) == 0


def test_disturbance_stamped_in_the_past_is_due_at_once():
    q = DisturbanceQueue()
    q.push(0.0, 1e-4, 0.0)
    assert len(q.pop_due(5.0)) == 1


@pytest.mark.parametrize("bad", [(0.0, math.nan, 0.0), (0.0, 0.0, math.inf), (math.nan, 0.0, 0.0),
                                 (0.0, True, 0.0), (0.0, "1", 0.0)])
def test_disturbance_rejects_non_finite(bad):
    q = DisturbanceQueue()
    with pytest.raises(DisturbanceError):
        q.push(*bad)
    assert len(q) == 0


@pytest.mark.parametrize("bad", [(0.0, 1e9, 0.0), (0.0, 0.0, 1e9), (0.0, -1.01, 0.0),
                                 (0.0, 0.0, -1.0001e4)])
def test_disturbance_rejects_out_of_range_and_names_the_limits(bad):
    q = DisturbanceQueue()
    with pytest.raises(DisturbanceError, match=r"\|d_u\| <= 1 N\*m and \|d_a\| <= 10000 V"):
        q.push(*bad)
    assert len(q) == 0


def test_disturbance_at_the_limits_is_queued_and_the_plant_runs_through_it():
    """The largest accepted values keep the plant's integrator going (a 1e9 V d_a did not)."""
    from hasel_model import HaselModel, HaselParameters
    from hasel_sim.disturbances import MAX_ABS_D_A_V, MAX_ABS_D_U_NM
    from hasel_sim.sim_core import SimRig

    for d_u, d_a in ((MAX_ABS_D_U_NM, 0.0), (0.0, MAX_ABS_D_A_V), (-MAX_ABS_D_U_NM, -MAX_ABS_D_A_V)):
        rig = SimRig(HaselModel(HaselParameters.default(4)), 1e-3)
        rig.schedule_disturbance(0.0, d_u, d_a)
        rig.apply_due_disturbances(0.0)
        assert (rig.d_u_nm, rig.d_a_v) == (d_u, d_a)
        for _ in range(200):
            sample = rig.tick()
        assert math.isfinite(sample.tip_m)


# ---------------------------------------------------------------- the lock-step loop
class FakeGraph:
    """A rig and a controller for LockstepScheduler.run: the controller answers each
    sample while ``alive`` (after ``delay`` fake seconds), a wall clock that moves only
    when the sim waits."""

    def __init__(self, period, alive=lambda t: True):
        self.period, self.t, self.wall = period, 0.0, 0.0
        self.alive, self.samples, self.stamp, self.count = alive, [], -math.inf, 0
        self.events = []

    def tick(self, advance):
        if advance:
            self.t = round(self.t + self.period, 9)
        self.samples.append(self.t)

    def spin_once(self, timeout):
        if self.alive(self.t) and self.stamp < self.t:
            self.wall += 0.001
            self.stamp, self.count = self.t, self.count + 1   # the answer to the sample
        else:
            self.wall += timeout

    def run(self, sched):
        sched.run(self.tick, self.spin_once, lambda: self.stamp, lambda: self.count,
                  lambda: self.t, on_event=lambda e, t: self.events.append((e, t)),
                  clock=lambda: self.wall)


def test_lockstep_loop_answers_every_sample_with_a_live_controller():
    g = FakeGraph(0.005)
    g.run(LockstepScheduler(0.005, 0.01, 0.5, duration_s=0.1))
    assert g.samples[0] == 0.0 and g.t == pytest.approx(0.1)
    assert g.count == 11 and g.events == []        # t = 0, 0.01, ..., 0.1 each answered
    assert g.wall == pytest.approx(0.011)          # never waited for a timeout


def test_lockstep_loop_runs_on_without_controller_and_waits_again_when_it_returns():
    g = FakeGraph(0.01, alive=lambda t: not (0.3 < t < 0.6))
    g.run(LockstepScheduler(0.01, 0.01, 0.2, duration_s=1.0))
    assert g.events[0] == ("timed_out", pytest.approx(0.31))
    assert g.events[1][0] == "back" and 0.6 <= g.events[1][1] <= 0.62
    # one timed-out wait only (0.2 s of wall), then the sim ran on without waiting
    assert 0.2 <= g.wall <= 0.2 + 0.001 * 100
    assert g.t == pytest.approx(1.0)


class LossyGraph(FakeGraph):
    """The sample at t = 0 is lost (its subscriber had not matched yet); a re-send of
    it arrives."""

    def __init__(self, period):
        super().__init__(period)
        self.received_first = False

    def spin_once(self, timeout):
        if self.t == 0.0 and not self.received_first:
            self.wall += timeout          # nothing arrives, nothing is answered
        else:
            super().spin_once(timeout)

    def resend(self):
        self.samples.append(self.t)
        self.received_first = True


def test_lockstep_loop_resends_a_lost_sample_and_stays_lock_step():
    g = LossyGraph(0.005)
    sched = LockstepScheduler(0.005, 0.01, 0.5, duration_s=0.1, resend_s=0.05)
    sched.run(g.tick, g.spin_once, lambda: g.stamp, lambda: g.count, lambda: g.t,
              on_event=lambda e, t: g.events.append((e, t)), clock=lambda: g.wall,
              resend=g.resend)
    assert sched.resends == 1 and g.samples[:2] == [0.0, 0.0]
    assert g.events == [] and g.count == 11         # no timed-out wait: every sample answered
    assert g.wall == pytest.approx(0.05 + 0.011)
    # without re-sending, the same loss times out and the sim runs on unanswered
    g = LossyGraph(0.005)
    g.run(LockstepScheduler(0.005, 0.01, 0.5, duration_s=0.1))
    assert g.events[0] == ("timed_out", 0.0) and g.wall >= 0.5


def test_lockstep_loop_resends_only_the_first_sample():
    # later samples go over matched links: a slow answer there is waited for, not re-sent
    g = FakeGraph(0.01, alive=lambda t: not (0.3 < t < 0.6))
    resent = []
    sched = LockstepScheduler(0.01, 0.01, 0.2, duration_s=1.0, resend_s=0.05)
    sched.run(g.tick, g.spin_once, lambda: g.stamp, lambda: g.count, lambda: g.t,
              on_event=lambda e, t: g.events.append((e, t)), clock=lambda: g.wall,
              resend=lambda: resent.append(g.t))
    assert resent == [] and sched.resends == 0
    assert g.events[0] == ("timed_out", pytest.approx(0.31))


def test_wait_for_startup_reports_what_is_missing():
    wall = [0.0]
    conds = {"pub": False}

    def spin(timeout):
        wall[0] += timeout
        if wall[0] >= 0.5:
            conds["pub"] = True
    left, waited = wait_for_startup(lambda: [k for k, v in conds.items() if not v], spin,
                                    wait_s=10.0, settle_s=1.0, clock=lambda: wall[0])
    assert left == [] and waited == pytest.approx(0.5, abs=0.06)
    assert wall[0] >= 1.5                          # settled afterwards
    left, _ = wait_for_startup(lambda: ["never"], spin, 0.3, 0.0, clock=lambda: wall[0])
    assert left == ["never"]
    assert startup_text(left, 0.3, 0.3) == "after 0.3 s still missing: never; starting anyway"
    assert startup_text([], 0.52, 10.0) == "graph matched after 0.52 s"


def test_lockstep_session_logs_the_gate_the_timeouts_and_the_end():
    g = FakeGraph(0.01, alive=lambda t: t < 0.2)
    info, warn = [], []
    lockstep_session(LockstepScheduler(0.01, 0.01, 0.2, duration_s=0.5), missing=lambda: [],
                     spin_once=g.spin_once, wait_s=1.0, settle_s=0.0, tick=g.tick,
                     last_stamp=lambda: g.stamp, command_count=lambda: g.count,
                     sim_time=lambda: g.t, ok=lambda: True, info=info.append,
                     warn=warn.append, clock=lambda: g.wall)
    assert info[0] == "graph matched after 0.00 s"
    assert len(warn) == 1 and "no command for t = 0.200 s" in warn[0]
    assert info[-1].startswith("lock-step done: 0.500 s sim")


@pytest.mark.parametrize("namespace, topic, warns", [
    ("/", "/clock", False),              # the default namespace: /clock is the rig's own
    ("", "/clock", False),
    ("/rig2", "/rig2/clock", False),     # remapped /clock:=clock (the launch files)
    ("/rig2", "/clock", True),           # namespaced but shared: two rigs would cross
    ("/lab/rig2", "/clock", True),
])
def test_shared_clock_warning(namespace, topic, warns):
    text = shared_clock_warning(namespace, topic)
    assert (text is not None) is warns
    if warns:
        ns = "/" + namespace.strip("/")
        assert "/clock:=clock" in text and f"{ns}/clock" in text
