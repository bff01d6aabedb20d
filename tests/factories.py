"""Builders of test data shared by several test modules."""

from __future__ import annotations

import numpy as np

from player import Channel, Clip, RotationChannel, Track
from player.maths import quaternion as quat


def random_clip(rng: np.random.Generator, tracks: int = 6) -> Clip:
    """A clip with translation, rotation (every interpolation), scale and free channels."""
    modes = ["constant", "linear", "cycle", "cycle_offset", "bounce"]
    rules = ["constant", "linear", "smooth", "clamped", "step", "step_next"]
    built = []
    for i in range(tracks):
        count = int(rng.integers(1, 9))
        times = np.cumsum(rng.uniform(0.05, 0.6, count)) - 0.3
        built.append(
            Track(
                f"node{i}",
                "translation",
                Channel(
                    times,
                    rng.normal(size=(count, 3)),
                    rule_out=list(rng.choice(rules, count)),
                    pre=str(rng.choice(modes)),
                    post=str(rng.choice(modes)),
                ),
            )
        )
        kind = ["step", "slerp", "squad", "cubic"][i % 4]
        extra = {}
        if kind == "cubic":
            extra = {"tangent_in": rng.normal(size=(count, 4)), "tangent_out": rng.normal(size=(count, 4))}
        if i % 3:  # given end angular velocities (for linear extrapolation)
            extra[("velocity_pre", "velocity_post")[i % 3 - 1]] = [0.3 * i, -0.2, 0.5]
        built.append(
            Track(
                f"node{i}",
                "rotation",
                RotationChannel(
                    times * 1.3,
                    quat.normalize(rng.normal(size=(count, 4))),  # cubic keys must be unit
                    interpolation=kind,
                    pre=str(rng.choice(modes)),
                    post=str(rng.choice(modes)),
                    **extra,
                ),
            )
        )
    built.append(
        Track("node0", "scale", Channel([0.0, 1.0, 2.5], rng.uniform(0.5, 2, (3, 3)), post="bounce"))
    )
    built.append(Track("mesh", "weights", Channel([0.0, 0.7], rng.uniform(0, 1, (2, 4)), post="cycle")))
    built.append(Track("head", "blink", Channel([0.0, 0.2, 0.4], [0.0, 1.0, 0.0], post="cycle_offset")))
    return Clip("random", built)
