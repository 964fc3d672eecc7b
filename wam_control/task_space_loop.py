"""The planar chapter 2 graph's in-loop lockstep ticks, compiled: the task-space controller's
spec offers this as its `loop_kernel` (rig_common/core/controller_spec.py).

The WAM bridge's loop (sim_bridge/bridge_node.py, _in_loop_tick) asks `run()` first on every
tick. It runs as many ticks as it may in one call of planar2_loop.run_ticks, then brings the
bridge, the controller, its cycle and the taps up to date, as the Python ticks would have left
them. It may not, and the Python tick runs, when the tick needs a decision made in Python:

- a live parameter change waits for the controller (it is applied at that tick);
- a topic with subscribers, or a tap's subscription check falling due (loop_host.Tap.quiet);
- /clock with subscribers, the run's last step, a progress line (ticks_in_place);
- a block being full (it is handed over between calls);
- the adaptation hold, a diverged law, a refused command (the kernel leaves the tick undone).

So the logs and the recording are those of the Python ticks, bit for bit (test_hosting.py runs
both, and the per-process graph). RIG_LOOP_KERNEL=0 turns it off.
"""

from __future__ import annotations

from typing import Any

from wam_control import planar2_loop as kernel


class PlanarLoop(kernel.CompiledTicks):
    """Ticks of `bridge` (a WamBridgeNode, wam_planar2) hosting `node` (the task-space
    controller, PlanarCycle on a compiled TaskSpaceCycle), in place."""

    def __init__(self, bridge: Any, node: Any) -> None:
        super().__init__(bridge.sim, node.cycle.inner)
        self.bridge, self.node = bridge, node

    @classmethod
    def offer(cls, bridge: Any, node: Any) -> PlanarLoop | None:
        """The loop, where this graph can run it: the compiled planar WAM without armature and
        contacts, the camera passing the pose through, the compiled cycle."""
        if not getattr(bridge, "measures_in_place", False):
            return None
        return cls(bridge, node) if cls.can_run(bridge.sim, node.cycle.inner) else None

    def _blocks(self) -> tuple[list[Any], Any] | None:
        """The taps of joint states, pose, command and state, and the log's block of the
        signals, once each has its block (after the first Python tick that fills it)."""
        b, c = self.bridge, self.node
        sinks = c._signal_sinks
        if sinks is None or len(sinks) != 1 or sinks[0][0] is None or sinks[0][2] is None:
            return None
        taps = [b.taps[b._js_topic], b.taps[b._pose_topic], c.taps.get(c._cmd_topic), sinks[0][0]]
        if any(t is None or t.block is None for t in taps):
            return None
        return taps, sinks[0][2]

    def run(self) -> bool:
        """Ticks in place, as many as may run now; whether there were any."""
        b, c = self.bridge, self.node
        self.cycle = c.cycle.inner  # a restart makes a new one
        if not c._armed or c._pending_params is not None or not self.ready():
            return False
        found = self._blocks()
        if found is None:
            return False
        taps, log = found
        blocks = [t.block for t in taps]
        blocks.insert(kernel.B_LOG, log)
        n = min(kernel.CHUNK, b.ticks_in_place(), *(t.quiet() for t in taps))
        n = min(n, *(blk.room for blk in blocks))
        if n < 1:
            return False
        buffers = [blk.buffers() for blk in blocks]
        self.at[:] = [k for _, _, k in buffers]
        start = self.at.copy()
        snap = c.params.snapshot
        ints, reals = self.ints, self.reals
        ints[kernel.I_LAST_STATE] = c._last_state_ns
        reals[kernel.F_MAX_ERROR] = snap["safety.max_tracking_error"]
        reals[kernel.F_MAX_TORQUE] = snap["safety.max_torque"]
        reals[kernel.F_MAX_ABS] = b.hold.max_abs
        reals[kernel.F_STATE_RATE] = snap.get("state_rate", 0.0)
        self.command[:] = b.hold.command
        before = b.sample["joint_states"]
        stamps = tuple(s for s, _, _ in buffers)
        rows = tuple(v for _, v, _ in buffers)
        done = self.call(n, b._sample_ns, stamps, rows)
        if done:
            self._book(done, rows, start, before, taps, log)
        return done > 0

    def _book(self, done, rows, start, before, taps, log) -> None:
        """The bridge, the controller and the blocks taken up after `done` ticks in place."""
        b, c = self.bridge, self.node
        if done > 1:  # the last cycle's trigger: the sample before the last step
            sample = rows[kernel.B_JOINTS][int(start[kernel.B_JOINTS]) + done - 2]
            trigger = (sample[: kernel.N].copy(), sample[2 * kernel.N :].copy())
        else:
            trigger = (before.position, before.effort)
        starts, commanded, ends = (self.times[:done, j].tolist() for j in range(3))
        command = self.command.copy()
        c.cycles_done_in_place(
            self.stamps_done, trigger, starts, commanded, int(self.ints[kernel.I_LAST_STATE]),
            command,
        )  # fmt: skip
        b.ticks_done_in_place(starts, commanded, ends, command)
        *measured, state = taps
        for tap in measured:  # joint states, pose, command: a message each tick
            tap.passed(done)
        state.passed(int(self.at[kernel.B_STATE] - start[kernel.B_STATE]))
        log.advance(done)
