"""The drive supervisor (pure): watchdog, e-stop, rejections, overruns -- each said once."""

from sim_bridge.plant import Plant
from sim_bridge.supervisor import Supervisor


class Log:
    def __init__(self):
        self.lines = []

    def warn(self, text):
        self.lines.append(('warn', text))

    def info(self, text):
        self.lines.append(('info', text))


def test_watchdog_expires_once_and_a_fresh_command_resumes():
    log, supervisor = Log(), Supervisor(timeout=0.1)
    assert not supervisor.expired(5.0, log)  # no command yet: nothing to time out
    supervisor.fresh(1.0, log)
    assert not supervisor.expired(1.1, log)
    assert supervisor.expired(1.1001, log) and supervisor.expired(1.5, log)
    assert [t for t in log.lines if 'watchdog' in t[1]] == [
        ('warn', 'watchdog: no command for 0.100 s (> 0.1 s): zero volts until a fresh command')]
    supervisor.fresh(1.6, log)
    assert not supervisor.stale and log.lines[-1] == ('info', 'fresh command: resuming')


def test_estop_latches_until_cleared_and_rejections_are_counted_per_reason():
    log, supervisor = Log(), Supervisor(timeout=0.1)
    supervisor.estop(log)
    supervisor.estop(log)
    supervisor.fresh(0.0, log)
    assert supervisor.estopped  # a command does not release it
    supervisor.clear_estop(log)
    assert not supervisor.estopped
    for _ in range(3):
        supervisor.rejected('motor_voltage[0]=nan is not finite', log)
    supervisor.rejected('motor_voltage has 2 values, expected 1', log)
    assert supervisor.rejections == {'motor_voltage[0]': 3,
                                     'motor_voltage has 2 values, expected 1': 1}
    assert sum(1 for kind, text in log.lines if 'rejected command' in text) == 2


def test_status_reports_overruns_and_the_plant_counters():
    supervisor = Supervisor(timeout=0.1)
    for lateness in (-1e-4, 2e-4, -1e-4, -1e-4):
        supervisor.tick(lateness)
    plant = Plant({'robot': 'dc_motor'})
    status = supervisor.status(plant)
    assert status['overrun_percent'] == '25.00'
    assert status['worst_lateness_ms'] == '0.200'
    assert status['rejected_commands'] == '0' and status['stale'] == 'false'
    assert status['longest_overrun_run'] == '1'


def test_jitter_percentiles_and_the_longest_run_of_overruns():
    supervisor = Supervisor(timeout=0.1)
    assert supervisor.jitter_ms()['jitter_p50_ms'] == ''
    lateness = [-2e-4] * 970 + [5e-4] * 25 + [-2e-4] * 3 + [3e-3] * 2  # 25 in a row, then 2
    for value in lateness:
        supervisor.tick(value)
    status = supervisor.status(Plant({'robot': 'dc_motor'}))
    assert status['longest_overrun_run'] == '25'
    assert status['jitter_p50_ms'] == '-0.200' and status['jitter_p99_ms'] == '0.500'
    assert float(status['jitter_p999_ms']) > 2.0  # the two late ones, at the 99.9th


def test_a_missing_controller_is_said_once():
    log, supervisor = Log(), Supervisor(timeout=0.1)
    supervisor.published(0.0)
    for now in (0.5, 1.5, 2.5, 3.5):
        supervisor.check_waiting(now, 0.0, True, log)
        supervisor.published(now)  # re-offers do not restart the count
    assert [t for t in log.lines if 'waiting' in t[1]] == [
        ('warn', 'lockstep: waiting for a command on motor_voltage (sim paused at t=0.000 s)')]


def test_realtime_scheduling_refused_is_said_and_not_asked_for_is_silent(monkeypatch):
    import os

    from sim_bridge import supervisor

    asked = []

    def refuse(pid, policy, param):
        asked.append((pid, policy, param.sched_priority))
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse, raising=False)
    monkeypatch.setattr(os, 'SCHED_FIFO', 1, raising=False)
    assert supervisor.request_realtime_scheduling(0) == '' and asked == []
    reason = supervisor.request_realtime_scheduling(50)
    assert asked == [(0, 1, 50)]  # the calling thread, FIFO, at the priority given
    assert reason.startswith('realtime_priority=50: SCHED_FIFO refused') and \
        'Operation not permitted' in reason and 'realtime_priority:=0' in reason
    monkeypatch.setattr(os, 'sched_setscheduler', lambda *args: None)
    assert supervisor.request_realtime_scheduling(50) == ''
