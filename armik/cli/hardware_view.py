"""The viewer side of ``armik mirror``: T/E/G keys and the bus HUD, as a ViewerExtension.

It talks only to the :class:`armik.control.io.ArmLink` it is given (never to armik.hardware),
so the viewer stays independent of the hardware bridge. The viewer itself sends the session's
q to the link and draws the link's present pose as the translucent ghost.
"""

from __future__ import annotations

from collections.abc import Callable

from armik.control.io import ArmLink, torque_refusal
from armik.viewer.extension import BaseExtension, ViewerContext
from armik.viewer.input import Action


class MirrorExtension(BaseExtension):
    """T torque on/off, E emergency stop, G follow mode; HUD with rate, latency, servo health.
    The app itself sends the pose, posts the link's messages and follows the arm in follow
    mode (see :class:`~armik.viewer.extension.ViewerContext`)."""

    #: Frames drawn before ``on_ready`` is called (the first ones build fonts and shaders).
    READY_AFTER_FRAMES = 3

    def __init__(self, link: ArmLink, *, on_ready: Callable[[], object] | None = None) -> None:
        self.link = link
        self.on_ready = on_ready  # called once the window is up (mirror: start the stream)
        self._frames = 0

    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """E stops the arm, T toggles torque, G toggles follow; True if the action was taken."""
        if action is Action.EMERGENCY_STOP:
            self.link.emergency_stop()
            ctx.notify("EMERGENCY STOP: torque off on every servo (T switches it back on)", 6.0)
            return True
        if action is Action.TOGGLE_TORQUE:
            st = self.link.status()
            on = not st.torque_on
            refusal = torque_refusal(st) if on else None
            if refusal is not None:  # nothing to switch on: the pose on screen stays
                ctx.notify(refusal)
                return True
            if on:
                # put the on-screen pose where the arm is, so torque-on does not pull it away
                present = self.link.read()
                if present is not None:
                    ctx.session.set_q(present, record=False)
            self.link.set_torque(on)
            ctx.notify("torque on: the arm follows the screen (soft start)" if on else
                       "torque off: an unbraked arm falls; support it")
            return True
        if action is Action.TOGGLE_FOLLOW:
            following = not self.link.status().following
            self.link.set_follow(following)
            ctx.notify("follow: torque off, move the arm by hand" if following else
                       "follow off: torque stays off until T")
            return True
        return False

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """Called every frame (``dt`` [s]); calls ``on_ready`` once the first frames are drawn."""
        self._frames += 1
        if self.on_ready is not None and self._frames > self.READY_AFTER_FRAMES:
            ready, self.on_ready = self.on_ready, None
            ready()

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """The status lines of the link: bus rate [Hz], latency [ms], torque or follow, faults."""
        st = ctx.status() or self.link.status()
        mode = "FOLLOW" if st.following else ("torque on" if st.torque_on else "torque off")
        cpu = st.extra.get("cpu_ms", float("nan"))
        lines = [f"bus {st.rate_hz:.0f} Hz  latency {st.latency_ms:.1f} ms  cpu {cpu:.2f} ms/cycle"
                 f"  {mode}"]
        for s in st.servos:
            temp = "--" if s.temperature_c is None else f"{s.temperature_c:.0f} C"
            volt = "--" if s.voltage_v is None else f"{s.voltage_v:.1f} V"
            load = st.extra.get(f"load_{s.servo_id}")
            lines.append(f"  {s.servo_id:>3} {s.joint:<10} {temp:>5} {volt:>6}"
                         + ("" if load is None else f"  load {load:.0f}")
                         + (f"  {s.error}" if s.error else ""))
        return lines

    def help_lines(self) -> list[tuple[str, str]]:
        """The keys this extension adds to the help panel."""
        return [("T", "torque on / off (servos)"), ("E", "emergency stop: torque off now"),
                ("G", "follow: torque off, the model follows the arm moved by hand")]
