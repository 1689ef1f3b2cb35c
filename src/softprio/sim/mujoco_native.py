"""MuJoCo's C step called from compiled code: one call per control period instead of a Python
loop over the substeps.

Why: a control period of ``ur5-static-torque`` is 4 substeps of ``mj_step`` (≈ 5 µs each);
around them the Python plant wrote the command, moved the obstacles, counted contacts and read
the applied torques, which inside the episode, interleaved with the tick, cost as much again as
the physics. Here one Numba function writes the command, runs the substeps through
``mj_step(const mjModel*, mjData*)`` and ``mj_kinematics`` (the functions the bindings' own
``mujoco.mj_step`` calls), places the moving obstacles' mocap bodies before each substep,
counts the robot-obstacle contacts from contact sensors and copies the applied torques.

The functions are called through their addresses in ``libmujoco`` (the library the ``mujoco``
package loaded), with the model's and data's own addresses (``MjModel._address``,
``MjData._address``). :func:`load` checks that both are there and that one compiled period
gives bit for bit what ``mujoco.mj_step`` gives on a test model; otherwise it returns None with
the reason, and the plant steps through the Python bindings (and says so).

A fatal MuJoCo error inside a compiled step (``mju_error``; none occurs on a valid model: the
arena running full is a warning) cannot be turned into a Python exception there and ends the
process; the Python step raises it instead (``plant.stepping = "python"``).
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _call_model_data(typingctx, function, model, data):
    """Call the C function at address ``function`` as ``void f(const mjModel*, mjData*)``."""

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return types.void(types.int64, types.int64, types.int64), codegen


@njit(cache=True)
def step_period(
    functions, model, data, substeps, command, ctrl, actuators, mocap_pos, mocap_ids, positions, sensordata,
    contact_adr, actuator_force, applied,
):  # fmt: skip
    """One control period: ctrl[actuators] = command; then per substep k the moving obstacles'
    mocap bodies to ``positions[k]`` (k, body, xyz) and ``mj_step``; then the obstacles to
    ``positions[substeps]`` and ``mj_kinematics``. Returns the most robot-obstacle contacts at
    any substep (the sum of the contact sensors at ``contact_adr``), or −1 without stepping when
    the command is not finite. ``applied`` gets the actuator forces [N·m] of the last substep."""
    for j in range(command.size):
        if not np.isfinite(command[j]):
            return -1
    for j in range(command.size):
        ctrl[actuators[j]] = command[j]
    most = 0
    for k in range(substeps + 1):
        for i in range(mocap_ids.size):
            for c in range(3):
                mocap_pos[mocap_ids[i], c] = positions[k, i, c]
        if k == substeps:
            break
        _call_model_data(functions[0], model, data)
        found = 0.0
        for a in contact_adr:
            found += sensordata[a]
        most = max(most, int(found))
    for j in range(applied.size):
        applied[j] = actuator_force[actuators[j]]
    _call_model_data(functions[1], model, data)
    return most


def _library_path(mujoco) -> str | None:
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(
        glob.glob(os.path.join(folder, "libmujoco.so*")) + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
    )
    return found[0] if found else None


@functools.lru_cache(maxsize=1)
def load() -> tuple[np.ndarray | None, str]:
    """(addresses of ``mj_step`` and ``mj_kinematics`` as an int64 array, "compiled") when the
    compiled step is usable here, else (None, the reason)."""
    import mujoco

    path = _library_path(mujoco)
    if path is None:
        return None, "python (libmujoco not found beside the mujoco package)"
    try:
        lib = ctypes.CDLL(path)
        functions = np.array(
            [ctypes.cast(lib.mj_step, ctypes.c_void_p).value, ctypes.cast(lib.mj_kinematics, ctypes.c_void_p).value],
            dtype=np.int64,
        )
    except (OSError, AttributeError) as exc:
        return None, f"python (cannot load MuJoCo's C functions: {exc})"
    reason = _self_test(mujoco, functions)
    return (functions, "compiled") if reason is None else (None, f"python ({reason})")


_TEST_MODEL = """<mujoco><option timestep="0.002"/><worldbody>
<body name="link" pos="0 0 0.3"><joint name="hinge" axis="0 1 0" damping="0.1"/>
<geom name="arm" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/></body>
<body name="wall" mocap="true" pos="0.25 0 0.1"><geom name="wall" type="box" size="0.05 0.2 0.05"/></body>
</worldbody><actuator><motor joint="hinge" ctrlrange="-5 5" ctrllimited="true"/></actuator>
<sensor><contact geom1="wall" data="found" num="1"/></sensor></mujoco>"""


def _self_test(mujoco, functions: np.ndarray) -> str | None:
    """None when compiled periods give bit for bit the bindings' states, contacts and forces on
    a test model (a hinged arm pushed into a moving wall), else what differs."""
    model = mujoco.MjModel.from_xml_string(_TEST_MODEL)
    if not hasattr(model, "_address"):
        return "this mujoco build exposes no MjModel._address"
    compiled, reference = mujoco.MjData(model), mujoco.MjData(model)
    if not hasattr(compiled, "_address"):
        return "this mujoco build exposes no MjData._address"
    command, applied = np.array([4.0]), np.zeros(1)
    actuators, mocap_ids, contact_adr = np.array([0]), np.array([0]), np.array([0])
    for period in range(60):
        positions = np.array([[[0.25 - 0.001 * (4 * period + k), 0.0, 0.1]] for k in range(5)])
        most = step_period(functions, model._address, compiled._address, 4, command, compiled.ctrl, actuators,
                           compiled.mocap_pos, mocap_ids, positions, compiled.sensordata, contact_adr,
                           compiled.actuator_force, applied)  # fmt: skip
        reference.ctrl[0] = command[0]
        expected = 0
        for k in range(4):
            reference.mocap_pos[0] = positions[k, 0]
            mujoco.mj_step(model, reference)
            expected = max(expected, reference.ncon)
        reference.mocap_pos[0] = positions[4, 0]
        mujoco.mj_kinematics(model, reference)
        same = (
            np.array_equal(compiled.qpos, reference.qpos) and np.array_equal(compiled.qvel, reference.qvel)
            and np.array_equal(compiled.xpos, reference.xpos) and compiled.time == reference.time
            and most == expected and applied[0] == reference.actuator_force[0]
        )  # fmt: skip
        if not same:
            return f"the compiled step differs from mujoco.mj_step on the self-test (period {period})"
    if not reference.ncon:  # the test must have exercised the contact count
        return "the self-test made no contact"  # pragma: no cover - the model is built to
    return None
