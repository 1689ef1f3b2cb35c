"""Start franky-sim (a MuJoCo FR3 behind the libfranka protocol) for trying softprio's Franka
connection without a robot: ``softprio franky-sim`` (or ``python -m softprio.connection.frankysim``).

The stock velocity/position loop of franky-sim 1.0.4 drives joint 7 with kv = 200 N·m·s/rad,
computed from the last state and applied over its 1 ms step. Joint 7's inertia with its
armature is about 0.085 kg·m² (fr3.xml: armature 0.074), so kv·Δt/I ≈ 2.4 > 2: the discrete
loop is unstable, held back only by its friction (0.25 N·m) at rest. Once joint 7 moves, it
falls into a limit cycle at its ±12 N·m torque limit, about ±0.08 rad/s for as long as the
simulator runs (measured here after any motion of joint 7). ``stable_gains`` halves joint 7's
gains (kv·Δt/I ≈ 1.2), the default here; ``--stock-gains`` keeps franky-sim's own.
"""

from __future__ import annotations

import argparse
import sys
import time

from softprio.errors import SoftprioError

#: franky-sim 1.0.4's gains with joint 7's halved (see the module's docstring).
STABLE_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 1000.0)
STABLE_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 100.0)


def serve(host: str = "127.0.0.1", stable_gains: bool = True, trace: str | None = None) -> None:
    """Run franky-sim headless at ``host`` until interrupted (blocking). With ``trace``, every
    simulation step appends a line ``monotonic time [s], largest joint speed [rad/s]`` to that
    file: the robot's own record of how it moved, whoever was connected."""
    try:
        import franky_sim
        from franky_sim.mujoco_simulator import MujocoSimulator
    except ImportError:
        raise SoftprioError("franky-sim is not installed: pip install 'softprio[robot]'") from None
    gains = {"kp": STABLE_KP, "kv": STABLE_KV} if stable_gains else {}
    with MujocoSimulator(enable_visualization=False) as sim:
        robot = sim.add_robot(**gains)
        if trace is not None:
            out = open(trace, "a")
            steps = [0]

            def record(_sim) -> None:
                out.write(f"{time.monotonic():.6f} {max(abs(x) for x in robot.inner_state.dq):.6f}\n")
                steps[0] += 1
                if steps[0] % 20 == 0:  # readable by a test within 20 ms
                    out.flush()

            sim.register_post_step_callback(record)
        with franky_sim.SimulationServer(sim, hostname_candidates=[host]) as server:
            print(f"franky-sim serving an FR3 at {host} ({'joint 7 gains halved' if gains else 'stock gains'}); "
                  "Ctrl+C stops it", flush=True)  # fmt: skip
            try:
                server.run_forever()
            except KeyboardInterrupt:
                pass


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="franky-sim: a MuJoCo FR3 behind the libfranka protocol")
    p.add_argument("--host", default="127.0.0.1", help="loopback address to serve on")
    p.add_argument("--stock-gains", action="store_true", help="franky-sim's own joint gains (joint 7 unstable)")
    p.add_argument("--trace", help="append 'time max|dq|' per simulation step to this file")
    a = p.parse_args(argv)
    serve(a.host, not a.stock_gains, a.trace)
    return 0


if __name__ == "__main__":
    sys.exit(main())
