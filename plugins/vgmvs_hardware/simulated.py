"""Simulated vendor connections: what the hardware tests' fakes (tests/plugins/hardware/fakes.py) and the
rehearsal's cell (scripts/rehearsal_cell.py) share. Neither a real arm nor the plugins use this module.

- :class:`SimulatedClock`: simulated seconds that the plugins' ``arm.CLOCK`` and the stand-ins share, which an ur
  plugin's servo thread drives while it streams;
- :class:`Limit`: ``franky.DoubleDynamicsLimit``;
- :class:`URBox`, :class:`SimulatedRTDEControl`, :class:`SimulatedRTDEReceive`, :class:`SimulatedDashboard`: the
  UR controller box and the parts of ur_rtde's three connection classes (with the SDK's signatures) that do not
  depend on how the arm moves; a subclass says that (``servoL``'s setpoint, ``servoStop``, ``moveL``,
  ``reuploadScript``, the box's ``tcp``).

Every stand-in connects to nothing but 127.0.0.1, and nothing here imports a vendor SDK.
"""

from __future__ import annotations

import datetime
import threading

import numpy as np

from vgmvs import se3

HOST = "127.0.0.1"


def check_host(hostname: str) -> None:
    assert hostname == HOST, f"a simulated connection connects to nothing but {HOST}"


class SimulatedClock:
    """Simulated seconds, shared by the plugins (``arm.CLOCK``) and the simulated connections.

    Alone, ``sleep`` advances the time. While a simulated UR controller drives it (``drivers`` > 0: the ur plugin's
    servo thread, in ``waitPeriod``), a sleep waits for :meth:`tick`, which passes one RTDE period at a time and
    only while the sleeper waits, so a run does the same on every machine however the threads are scheduled.
    ``cond`` guards the time.
    """

    def __init__(self, t: float = 0.0) -> None:
        self.t = t
        self.cond = threading.Condition()
        self.drivers = 0  # connected simulated RTDE control interfaces
        self.until: float | None = None  # the sleeping thread's wake-up time

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        if seconds <= 0:
            return
        with self.cond:
            target = self.t + seconds
            if not self.drivers:
                self.advance(seconds)
                return
            self.until = target
            self.cond.notify_all()
            while self.t < target:  # no tolerance: a sleep shorter than round-off still takes a tick
                if not self.cond.wait(timeout=10.0):
                    raise RuntimeError("the simulated clock stalled: no servo thread drives it")
            self.until = None

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` pass now (a sleep alone, a tick, a blocking vendor move)."""
        with self.cond:
            self.t += max(0.0, seconds)
            self.cond.notify_all()

    def tick(self, period: float) -> None:
        """One RTDE period, if a thread waits for time to pass; else return soon (the caller may be stopping)."""
        with self.cond:
            if self.until is None or self.t >= self.until:
                self.cond.wait(timeout=0.02)
            if self.until is not None and self.t < self.until:
                self.advance(self.tick_seconds(period))

    def tick_seconds(self, period: float) -> float:
        """How much of a period a tick passes: all of it (a subclass may stop at the sleeper's wake-up time)."""
        return period


class Limit:
    """franky.DoubleDynamicsLimit: get / set."""

    def __init__(self, value: float) -> None:
        self.value = value

    def get(self) -> float:
        return self.value

    def set(self, value: float) -> None:
        self.value = float(value)


def ur_pose_to_T(pose) -> np.ndarray:
    """A UR pose ``[x, y, z, rx, ry, rz]`` (m, rotation vector) as a 4x4 transform."""
    p = np.asarray(pose, dtype=np.float64)
    return se3.make(se3.rotvec_to_matrix(p[3:6]), p[:3])


class URBox:
    """The UR controller box that the RTDE interfaces and the dashboard talk to: its safety and script state.
    ``tcp()`` (a subclass's) is the TCP's pose now."""

    def __init__(self, clock: SimulatedClock) -> None:
        self.clock = clock
        self.protective_stop = self.emergency_stop = False
        self.connected = self.script_running = True
        self.unlocks = 0

    def tcp(self) -> np.ndarray:
        raise NotImplementedError


class _Connection:
    """A connection to a :class:`URBox`: the host check, the connection state."""

    box: URBox  # set by whoever installs the class in the vendor's module

    def __init__(self, hostname) -> None:
        check_host(hostname)
        self.box = type(self).box  # kept: a close may come after the class's box is undone

    def isConnected(self):
        return self.box.connected

    def reconnect(self):
        self.box.connected = True
        return True

    def disconnect(self):
        pass


class SimulatedRTDEControl(_Connection):
    """``rtde_control.RTDEControlInterface``'s connection, script state and servo pacing on a :class:`URBox`; a
    subclass moves the arm (``_servo``, ``servoStop``, ``moveL``) and uploads the script (``reuploadScript``)."""

    def __init__(self, hostname, frequency=-1.0, flags=1, ur_cap_port=50002, rt_priority=0):
        super().__init__(hostname)
        self.frequency = frequency if frequency > 0 else 500.0
        with self.box.clock.cond:
            self.box.clock.drivers += 1
        self._connected = True

    def isProgramRunning(self):
        return self.box.script_running

    def initPeriod(self):
        return datetime.timedelta(seconds=self.box.clock.now())

    def waitPeriod(self, arg0):
        self.box.clock.tick(1.0 / self.frequency)

    def servoL(self, arg0, arg1, arg2, arg3, arg4, arg5):
        if self.box.protective_stop or not self.box.script_running:
            return False
        self._servo(arg0, (arg1, arg2, arg3, arg4, arg5))
        return True

    def _servo(self, pose, params: tuple) -> None:
        """Take the setpoint ``pose`` (speed, acceleration, time, lookahead time, gain in ``params``)."""
        raise NotImplementedError

    def stopScript(self):
        self.box.script_running = False

    def disconnect(self):
        if self._connected:
            self._connected = False
            with self.box.clock.cond:
                self.box.clock.drivers -= 1


class SimulatedRTDEReceive(_Connection):
    """``rtde_receive.RTDEReceiveInterface`` on a :class:`URBox`."""

    def __init__(self, hostname, frequency=-1.0, variables=(), verbose=False, use_upper_range_registers=False,
                 rt_priority=0):
        super().__init__(hostname)

    def getActualTCPPose(self):
        T = self.box.tcp()
        return [*map(float, T[:3, 3]), *map(float, se3.matrix_to_rotvec(T[:3, :3]))]

    def isProtectiveStopped(self):
        return self.box.protective_stop

    def isEmergencyStopped(self):
        return self.box.emergency_stop


class SimulatedDashboard(_Connection):
    """``dashboard_client.DashboardClient`` on a :class:`URBox`: unlocks a protective stop."""

    def __init__(self, hostname, port=29999, verbose=False):
        super().__init__(hostname)

    def connect(self, timeout_ms=2000):
        pass

    def closeSafetyPopup(self):
        pass

    def unlockProtectiveStop(self):
        self.box.unlocks += 1
        self.box.protective_stop = False
        self.box.script_running = False  # a protective stop ends the control script: it must be uploaded again
