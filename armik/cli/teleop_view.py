"""The viewer side of ``armik teleop``: the follower's measured pose as the model, the leader's
pose (mapped onto the follower's joints) as the translucent ghost, E / T for the follower.

Like :mod:`armik.cli.hardware_view` it talks only to links (:class:`armik.control.io.ArmLink`
and a plain pose source), never to armik.hardware.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from armik.cli.hardware_view import MirrorExtension
from armik.control.io import ArmLink, LinkStatus
from armik.viewer.extension import ViewerContext
from armik.viewer.input import Action


class TeleopLink:
    """The follower's link as the viewer sees it in teleop: the screen never commands the arm
    (``send`` is ignored: the leader does), and the status says "following" so the app draws
    the follower's measured pose (:meth:`read`)."""

    def __init__(self, follower: ArmLink) -> None:
        self.follower = follower

    def send(self, q: np.ndarray) -> None:
        """Ignored: in teleop the leader drives the follower, not the screen."""

    def read(self) -> np.ndarray | None:
        """The follower's measured model pose, or None before its first read."""
        return self.follower.read()

    def status(self) -> LinkStatus:
        """The follower's status, marked following (the model shows the measured pose)."""
        return dataclasses.replace(self.follower.status(), following=True)

    def set_torque(self, on: bool) -> None:
        """Torque on (soft start, from where the follower stands) or off on the follower."""
        self.follower.set_torque(on)

    def emergency_stop(self) -> None:
        """Torque off on the follower now."""
        self.follower.emergency_stop()

    def set_follow(self, on: bool) -> None:
        """Nothing: in teleop the follower follows the leader."""


class TeleopExtension(MirrorExtension):
    """E stops the follower, T toggles its torque; the ghost is the leader's pose mapped onto
    the follower's joints (``leader_pose()``); the HUD says teleop."""

    def __init__(self, link: TeleopLink, leader_pose: Callable[[], np.ndarray | None]) -> None:
        super().__init__(link)
        self.teleop_link = link
        self.leader_pose = leader_pose

    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """E and T as in mirror (on the follower); G does nothing here."""
        if action is Action.TOGGLE_FOLLOW:
            ctx.notify("teleop: the follower follows the leader (E stops it, T toggles torque)")
            return True
        return super().on_action(action, ctx)

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """Every frame: the ghost is the leader's mapped pose (hidden before its first read)."""
        super().update(dt, ctx)
        ctx.ghost_q = self.leader_pose()

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """The follower's bus lines, "teleop" instead of "FOLLOW"."""
        lines = super().hud_lines(ctx)
        st = ctx.status() or self.link.status()
        mode = "torque on" if self.teleop_link.follower.status().torque_on else "torque off"
        if lines:
            lines[0] = lines[0].replace("FOLLOW", f"teleop, follower {mode}")
        if not st.connected:
            lines.insert(0, f"follower {st.state}")
        return lines

    def help_lines(self) -> list[tuple[str, str]]:
        """The keys this extension adds to the help panel."""
        return [("T", "follower torque on / off"), ("E", "emergency stop: follower torque off"),
                ("ghost", "the leader's pose; the model is the follower as measured")]
