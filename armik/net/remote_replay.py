"""``armik replay CLIP --remote ENDPOINT``: the replay plan sampled here and played on the
served arm as one timed trajectory.

The clip was checked against the hardware file's limits before this runs
(:func:`armik.cli.replay.prepare`); the served joints must be the file's. The plan starts from
the served arm's present pose (a soft move to the first key) and is sampled at the server's
stream rate; the server plays it through its own safety gate, and a trajectory it refuses or
aborts (another client's goal, our silence) ends the replay with an error. While it plays this
client keeps its heartbeat, so the server's watchdog holds the arm if this process dies.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

import numpy as np

from armik.errors import ArmikError, BusError, ConfigError
from armik.hardware.player import ReplayRecord
from armik.net import wire
from armik.net.client import RemoteArm, RemoteLink


def sample_plan(plan: Any, q_index: Sequence[int], period: float) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """``plan`` sampled every ``period`` [s] and at its end: times (m,) [s] and the servos'
    poses (m, n) [rad]. ArmikError if a pose is not finite."""
    n = max(1, int(np.ceil(plan.duration / period)))
    times = np.minimum(np.arange(n + 1) * period, plan.duration)
    times = np.unique(times)
    if times.size < 2:
        times = np.array([0.0, max(plan.duration, period)])
    Q = np.array([np.asarray(plan.pose(min(t, plan.duration)))[list(q_index)] for t in times])
    if not np.all(np.isfinite(Q)):
        k = int(np.flatnonzero(~np.all(np.isfinite(Q), axis=1))[0])
        raise ArmikError(f"the replay's pose at t = {times[k]:.3f} s is not finite; nothing "
                         "was sent")
    return times, Q


def play_remote(prep: Any, endpoint: str, *, name: str | None = None, config: Any = None,
                loops: int = 1, return_home: bool = False, hold: bool = False,
                status: TextIO, stop: threading.Event | None = None,
                on_pose: Callable[[np.ndarray], None] | None = None,
                on_link: Callable[[Any], None] | None = None,
                on_plan: Callable[[Any], None] | None = None,
                clock: Callable[[], float] = time.monotonic) -> ReplayRecord:
    """Play ``prep`` (a :class:`armik.cli.replay.Prepared`) on the arm served at
    ``endpoint``; returns what was sent. Torque goes off at the end unless ``hold``.
    ``on_plan(plan)`` sees the plan before the trajectory is sent (the view times the clip's
    props by it), as in a local replay."""
    from armik.anim.replay import plan_replay

    remote = RemoteArm(endpoint, name=name, config=config, clock=clock)
    remote.open()
    try:
        joints = [s.joint for s in prep.cfg.servos]
        if list(remote.joints) != joints:
            raise ConfigError(f"the arm served at {endpoint} drives joints "
                              f"{', '.join(remote.joints)}; {prep.cfg.path} has "
                              f"{', '.join(joints)}", field="--remote",
                              hint="pass the hardware file the server uses")
        why = remote.take_lease()
        if why:
            raise ArmikError(f"replay {prep.clip_path.name}: {why}; nothing was sent")
        q_index = list(prep.q_index)
        if on_link is not None:
            on_link(RemoteLink(remote, q_index, prep.model.dof))
        present = remote.wait_present()
        out = remote.control("torque", on=True)
        if not out.get("ok"):
            raise ArmikError(f"replay: the server kept torque off: {out.get('message', '')}")
        # the trajectory starts once torque is on at the present pose: started earlier, the soft
        # start (30 deg/s) would still be chasing the clip
        remote.wait_torque(True, timeout_s=30.0)
        clip = prep.clip
        q_now = clip.values[0].copy()
        q_now[q_index] = present
        home = prep.model.rest_pose() if return_home else None
        plan = plan_replay(clip, q_now, prep.limits.velocity, loops=loops, home=home)
        if on_plan is not None:
            on_plan(plan)
        times, Q = sample_plan(plan, q_index, remote.period)
        traj_id = secrets.randbelow(2**32 - 1) + 1
        rec = ReplayRecord(plan)
        duration = remote.upload(traj_id, times, Q)
        rec.t0 = clock()
        for t in times:
            rec.sent.append((rec.t0 + float(t), np.asarray(plan.pose(float(t)))))
        _follow(remote, prep, plan, traj_id, duration, rec, status, stop, on_pose, clock)
        return rec
    finally:
        remote.close(torque_off=not hold)


def _follow(remote: RemoteArm, prep: Any, plan: Any, traj_id: int, duration: float,
            rec: ReplayRecord, out: TextIO, stop: threading.Event | None,
            on_pose: Callable[[np.ndarray], None] | None, clock: Callable[[], float]) -> None:
    """Wait for the served trajectory to end, printing progress once a second."""
    name = prep.clip_path.name
    last_print = -1.0
    deadline = rec.t0 + duration + 30.0
    while True:
        t = min(clock() - rec.t0, duration)
        if on_pose is not None:
            on_pose(np.asarray(plan.pose(t)))
        if stop is not None and stop.is_set():
            remote.control("release")  # the server holds the pose
            remote.leased = False
            rec.stopped = True
            print(f"replay {name}: stopped", file=out, flush=True)
            return
        st = remote.state()
        if st is not None and st.traj_id == traj_id:
            if st.traj_state == wire.TRAJ_DONE:
                print(f"replay {name}: done, t = {duration:.2f} s", file=out, flush=True)
                return
            if st.traj_state == wire.TRAJ_ABORTED:
                raise ArmikError(f"replay {name}: the server aborted the trajectory at "
                                 f"t = {t:.2f} s ({st.message or 'another goal or a lost lease'})")
        if st is not None and st.stream == "stopped":
            raise BusError(f"the served arm stopped: {st.message}")
        if remote.state_age() > 2.0 or clock() > deadline:
            raise BusError(f"the armik server at {remote.endpoint} stopped answering during "
                           "the replay; its watchdog holds the arm")
        if t - last_print >= 1.0:
            last_print = t
            print(f"replay {name}: {plan.segment_at(t).label}, t = {t:5.2f} / "
                  f"{duration:.2f} s", file=out, flush=True)
        time.sleep(0.02)
