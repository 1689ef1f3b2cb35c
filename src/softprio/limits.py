"""Joint position, velocity and acceleration limits as linear rows in α (paper eq. 14-15).

With the command columns U (nv × n_t) and the tick Δt:

acceleration level (q̈ = U α, q̇⁺ = q̇ + U α Δt, q⁺ = q + q̇ Δt + ½ U α Δt²; the paper's
eq. 15 drops the q̇ Δt term):
    −a_max ≤ U α ≤ a_max
    −v̄_lo − q̇ ≤ U α Δt ≤ v̄_up − q̇
    q_min − q − q̇ Δt ≤ ½ U α Δt² ≤ q_max − q − q̇ Δt

velocity level (q̇ = U α, q⁺ = q + U α Δt, q̈ ≈ (U α − q̇)/Δt):
    −v̄_lo ≤ U α ≤ v̄_up,   q_min − q ≤ U α Δt ≤ q_max − q,
    q̇ − a_max Δt ≤ U α ≤ q̇ + a_max Δt

The velocity bounds v̄ include the *viability* (braking-distance) bound of Del Prete
(RA-L 2018): the next state (q⁺, q̇⁺) must still be able to stop before the limit with
deceleration a_max, q⁺ + q̇⁺²/(2 a_max) ≤ q_max. At acceleration level
q⁺ = q + Δt (q̇ + q̇⁺)/2 exactly, so the condition is q̇⁺²/(2a) + q̇⁺Δt/2 ≤ q_max − q − q̇Δt/2;
at velocity level q⁺ = q + q̇⁺Δt, so q̇⁺²/(2a) + q̇⁺Δt ≤ q_max − q. Both are solved exactly
for q̇⁺ (no linearisation), and both are recursively feasible: braking at a_max from a
viable state gives a viable state. At acceleration level the last, partial braking tick
can overshoot the continuous braking distance q̇²/(2a) by up to aΔt²/8, which the bound
keeps as a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softprio.robot import JointLimits


@dataclass(frozen=True)
class LimitSettings:
    """Which joint limit rows to add to the tuning QP."""

    position: bool = True
    velocity: bool = True
    acceleration: bool = True
    viability: bool = True


def braking_velocity(distance: np.ndarray, a_max: np.ndarray, dt: float, c: float) -> np.ndarray:
    """Largest v ≥ 0 [rad/s] with v²/(2a) + c·v·Δt ≤ distance [rad] (distance clipped at 0)."""
    d = np.maximum(distance, 0.0)
    return a_max * (-c * dt + np.sqrt((c * dt) ** 2 + 2.0 * d / a_max))


def velocity_bounds(
    q: np.ndarray, v: np.ndarray, limits: JointLimits, dt: float, level: str, viability: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bound on the next-tick joint velocity q̇⁺ [rad/s]."""
    lo, up = -limits.v_max, limits.v_max.copy()
    if viability:
        a = limits.a_max
        if level == "acceleration":
            c, margin = 0.5, 0.125 * a * dt * dt
            d_up = limits.q_max - q - 0.5 * v * dt - margin
            d_lo = q - limits.q_min + 0.5 * v * dt - margin
        else:
            c, d_up, d_lo = 1.0, limits.q_max - q, q - limits.q_min
        up = np.minimum(up, braking_velocity(d_up, a, dt, c))
        lo = np.maximum(lo, -braking_velocity(d_lo, a, dt, c))
    return lo, up


def joint_limit_rows(
    columns: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    limits: JointLimits,
    dt: float,
    level: str,
    settings: LimitSettings,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Rows (A, lower, upper, names) with lower ≤ A α ≤ upper for the enabled limits."""
    blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, str]] = []
    v_lo, v_up = velocity_bounds(q, v, limits, dt, level, settings.viability)
    if level == "acceleration":
        if settings.acceleration:
            blocks.append((columns, -limits.a_max, limits.a_max, "acc"))
        if settings.velocity or settings.viability:
            blocks.append((columns * dt, v_lo - v, v_up - v, "vel"))
        if settings.position:
            base = q + v * dt
            blocks.append((columns * (0.5 * dt * dt), limits.q_min - base, limits.q_max - base, "pos"))
    elif level == "velocity":
        if settings.velocity or settings.viability:
            blocks.append((columns, v_lo, v_up, "vel"))
        if settings.position:
            blocks.append((columns * dt, limits.q_min - q, limits.q_max - q, "pos"))
        if settings.acceleration:
            blocks.append((columns, v - limits.a_max * dt, v + limits.a_max * dt, "acc"))
    else:
        raise ValueError(f"control level must be 'acceleration' or 'velocity', got {level!r}")
    if not blocks:
        nt = columns.shape[1]
        return np.zeros((0, nt)), np.zeros(0), np.zeros(0), []
    nv = columns.shape[0]
    names = [f"{tag}[{j}]" for *_, tag in blocks for j in range(nv)]
    return (
        np.vstack([b[0] for b in blocks]),
        np.concatenate([b[1] for b in blocks]),
        np.concatenate([b[2] for b in blocks]),
        names,
    )


def brake_step(v: np.ndarray, a_max: np.ndarray, period: float) -> np.ndarray:
    """One period of the safe stop from joint velocities ``v`` [rad/s]: every joint slowed in
    proportion, so the arm stays on its path, the most loaded joint at its ``a_max`` [rad/s²]."""
    remaining = float(np.max(np.abs(v) / a_max))  # [s] to rest at full braking
    if remaining <= period:
        return np.zeros_like(v)
    return v * (1.0 - period / remaining)
