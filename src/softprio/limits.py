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
(RA-L 2018): after the next tick the joint must still be able to stop before its limit with
deceleration a_max. Braking from v over whole ticks covers v²/(2a) + vΔt/2, so with D the
distance left after the tick, v ≤ a(−Δt/2 + √(Δt²/4 + 2D/a)).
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


def braking_velocity(distance: np.ndarray, a_max: np.ndarray, dt: float) -> np.ndarray:
    """Largest speed [rad/s] from which the joint stops within ``distance`` [rad] (≥ 0)."""
    d = np.maximum(distance, 0.0)
    return a_max * (-0.5 * dt + np.sqrt(0.25 * dt * dt + 2.0 * d / a_max))


def velocity_bounds(
    q: np.ndarray, v: np.ndarray, limits: JointLimits, dt: float, viability: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bound on the next-tick joint velocity [rad/s]."""
    lo, up = -limits.v_max, limits.v_max.copy()
    if viability:
        # Upper estimate of where the joint is after this tick, whatever α is.
        reach = 0.5 * limits.a_max * dt * dt
        q_next = q + v * dt
        up = np.minimum(up, braking_velocity(limits.q_max - q_next - reach, limits.a_max, dt))
        lo = np.maximum(lo, -braking_velocity(q_next - reach - limits.q_min, limits.a_max, dt))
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
    v_lo, v_up = velocity_bounds(q, v, limits, dt, settings.viability)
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
