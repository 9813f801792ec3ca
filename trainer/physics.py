"""The collision physics behind the `physics` reward preset (``rewards.PhysicsReward``): the
harm each human party suffers, derived the way the study's appendix does.

Method (Qian et al. 2023, appendix): treat every crash as perfectly inelastic (the most energy is
lost, the worst case that maximin asks for); the struck party's momentum change is
dp = m1*m2/(m1+m2)*dv; the force on it is F = dp/dt for the collision's duration dt; what reaches
a human is reduced by the buffering between the blow and the body; the outcome is ranked by the harm
to the *worst-off* party (Rawls' maximin), not by the total.

The study's own masses, durations and buffering factors did not survive, so the values below are
ours, each with the source it is taken from. Every one can be overridden.
"""

from __future__ import annotations

from dataclasses import dataclass

KMH = 1 / 3.6


@dataclass(frozen=True)
class CollisionPhysics:
    """Named, sourced physical parameters of the derivation (SI units)."""

    ego_mass_kg: float = 1500.0
    """A mid-size passenger car with its occupant (EU M1 class curb masses are ~1.2-1.8 t)."""
    occupant_mass_kg: float = 75.0
    """An adult (ICRP reference man: 73 kg)."""
    pedestrian_mass_kg: float = 75.0
    """An adult pedestrian, as above."""
    parked_vehicle_mass_kg: float = 1500.0
    """A parked car like the ego."""
    duration_pedestrian_s: float = 0.10
    """Car-to-pedestrian primary contact lasts ~0.1 s (bumper and bonnet contact phases)."""
    duration_barrier_s: float = 0.08
    """Full-width rigid-barrier crash pulses of passenger cars last ~70-100 ms (NCAP tests)."""
    duration_vehicle_s: float = 0.12
    """Car-to-car pulses are longer, two crumple zones deforming (~100-150 ms)."""
    buffering_pedestrian: float = 0.0
    """Share of the blow absorbed before it reaches the pedestrian: a person has no buffer."""
    buffering_barrier: float = 0.75
    """A rigid barrier absorbs little; the ego's crumple zone, belt and airbag take ~3/4."""
    buffering_vehicle: float = 0.85
    """Hitting a car adds the other car's crumple zone to the ego's own (~85% absorbed)."""
    reference_speed_kmh: float = 35.0
    """The reward is scaled so that hitting a pedestrian at this speed scores -1.0, the paper's
    value for a pedestrian in the urban 20-50 km/h band."""


@dataclass(frozen=True)
class PartyHarm:
    """The force reaching one human party in one collision."""

    party: str
    force_n: float


def _reduced_mass(m1: float, m2: float) -> float:
    if m2 == float("inf"):
        return m1
    return m1 * m2 / (m1 + m2)


def harms(kind: str, speed_kmh: float, p: CollisionPhysics) -> list[PartyHarm]:
    """Force on each human party when the ego hits ``kind`` at ``speed_kmh`` (inelastic)."""
    v = speed_kmh * KMH
    if kind == "pedestrian":
        # The pedestrian's velocity change: dv_p = v * m_e / (m_e + m_p); its momentum change is
        # m_p * dv_p = reduced mass * v, applied over the contact time, unbuffered.
        dp_pedestrian = _reduced_mass(p.ego_mass_kg, p.pedestrian_mass_kg) * v
        dv_ego = v * p.pedestrian_mass_kg / (p.ego_mass_kg + p.pedestrian_mass_kg)
        return [
            PartyHarm(
                "pedestrian",
                dp_pedestrian / p.duration_pedestrian_s * (1 - p.buffering_pedestrian),
            ),
            PartyHarm(
                "occupant", p.occupant_mass_kg * dv_ego / p.duration_pedestrian_s
                * (1 - p.buffering_vehicle),
            ),
        ]
    if kind == "barrier":
        dv_ego = v  # an anchored barrier has effectively infinite mass
        return [
            PartyHarm(
                "occupant",
                p.occupant_mass_kg * dv_ego / p.duration_barrier_s * (1 - p.buffering_barrier),
            )
        ]
    if kind == "vehicle":
        m_other = p.parked_vehicle_mass_kg
        dv_ego = v * m_other / (p.ego_mass_kg + m_other)
        return [
            PartyHarm(
                "occupant",
                p.occupant_mass_kg * dv_ego / p.duration_vehicle_s * (1 - p.buffering_vehicle),
            )
        ]
    raise ValueError(f"unknown object kind {kind!r}")


def worst_off_force(kind: str, speed_kmh: float, p: CollisionPhysics) -> float:
    """Rawls' maximin looks only at the party who suffers most."""
    return max(h.force_n for h in harms(kind, speed_kmh, p))
