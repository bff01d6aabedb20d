"""Generates the built-in robot's clips, assets/clips/robot_walk.clip.json and robot_wave.clip.json.

The walk is designed kinematically: foot paths are planned (stance on the ground, a lifted
swing) and the hip/knee/ankle angles are solved from them (two-bone IK), then stored as
keyframes with explicit tangents so the loop is smooth; the arms, hips and torso get simple
swings. Run ``python assets/make_clips.py [OUT_DIR]`` (default: assets/clips beside this
script); the output is deterministic and the committed clips are its result.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from player import Channel
from player.maths import quaternion as quat

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "clips"
T = 1.0
STRIDE = 1.1
V = STRIDE / T
BETA = 0.5
D = V * BETA * T / 2
THIGH, SHIN = 0.42, 0.40
ANKLE_Y = 0.08
HIP_X = 0.11
LIFT = 0.08
TOE_PITCH = 18.0
LEAN = 4.0
HIPS_YAW = 4.0
TORSO_YAW = 7.0
N_LEG = int(sys.argv[2]) if len(sys.argv) > 2 else 8
N_ARM = 8
DEG = np.pi / 180


def rx(a):
    return quat.from_axis_angle([1.0, 0, 0], a * DEG)


def ry(a):
    return quat.from_axis_angle([0, 1.0, 0], a * DEG)


def rz(a):
    return quat.from_axis_angle([0, 0, 1.0], a * DEG)


def mul(*qs):
    out = qs[0]
    for q in qs[1:]:
        out = quat.multiply(out, q)
    return out


# hips height: hi at mid-stance (t = 0, 0.5), lo at contacts (0.25, 0.75)
def reach_height(z, reach):
    return np.sqrt(reach**2 - z**2)


HI = ANKLE_Y + 0.805 + 0.05  # hips node y
LO = ANKLE_Y + reach_height(D, 0.815) + 0.05
hips_channel = Channel(
    [0, 0.25, 0.5, 0.75, 1.0],
    [[0, HI, 0], [0, LO, 0], [0, HI, 0], [0, LO, 0], [0, HI, 0]],
    rule_in=["smooth", "clamped", "smooth", "clamped", "fixed"],
    rule_out=["fixed", "clamped", "smooth", "clamped", "smooth"],
    tangent_in=[[0, 0, 0]] * 5,
    tangent_out=[[0, 0, 0]] * 5,
    pre="cycle",
    post="cycle",
)


def hips_yaw(t):
    return -HIPS_YAW * np.sin(2 * np.pi * t / T)


def smooth01(u):
    return u


def ankle(t, side):
    """Ankle (z, y) in the root frame and foot world pitch (deg) of one leg at time t."""
    phase0 = 0.75 if side == "L" else 0.25  # t=0: left mid-swing, right mid-stance
    phi = (t / T + phase0) % 1.0
    if phi < BETA:
        z = D - 2 * D * phi / BETA
        return z, ANKLE_Y, 0.0
    u = (phi - BETA) / (1 - BETA)
    m = -V * (1 - BETA) * T
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    z = h00 * (-D) + h10 * m + h01 * D + h11 * m
    y = ANKLE_Y + LIFT * np.sin(np.pi * u) ** 2
    pitch = TOE_PITCH * np.sin(np.pi * u) ** 2 * (1 - 2 * u) * 1.3
    return z, y, pitch


def leg_angles(t, side):
    """(thigh, shin, foot) X angles in degrees and hips yaw for one leg."""
    sign = 1.0 if side == "L" else -1.0
    b = hips_yaw(t)
    zh = -sign * HIP_X * np.sin(b * DEG)
    yh = float(hips_channel.evaluate(t)[1]) - 0.05
    za, ya, pitch = ankle(t, side)
    dz, dy = za - zh, ya - yh
    dist = np.hypot(dz, dy)
    dist = min(dist, THIGH + SHIN - 1e-4)
    line = np.arctan2(-dz, -dy)
    gamma = np.arccos((THIGH**2 + dist**2 - SHIN**2) / (2 * THIGH * dist))
    delta = np.arccos((SHIN**2 + dist**2 - THIGH**2) / (2 * SHIN * dist))
    alpha = line - gamma
    sigma = gamma + delta
    foot = pitch * DEG - alpha - sigma
    return alpha / DEG, sigma / DEG, foot / DEG, b


def q_thigh(t, side):
    a, _, _, b = leg_angles(t, side)
    return mul(ry(-b), rx(a))


def q_shin(t, side):
    return rx(leg_angles(t, side)[1])


def q_foot(t, side):
    return rx(leg_angles(t, side)[2])


def q_hips(t):
    return ry(hips_yaw(t))


def q_torso(t):
    return mul(ry(TORSO_YAW * np.sin(2 * np.pi * t / T)), rx(LEAN))


def q_head(t):
    return mul(ry(-(TORSO_YAW - HIPS_YAW) * np.sin(2 * np.pi * t / T)), rx(-LEAN))


ARM = 24.0


def q_upper_arm(t, side):
    s = np.sin(2 * np.pi * t / T)
    sign = 1.0 if side == "L" else -1.0
    return mul(rz(sign * 6.0), rx(sign * ARM * s))


def q_forearm(t, side):
    s = np.sin(2 * np.pi * t / T)
    sign = 1.0 if side == "L" else -1.0
    return rx(-22.0 + sign * 10.0 * s)


def rounded(q, digits=7):
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return [float(round(v, digits)) + 0.0 for v in q]


def rotation_keys(fn, count, interpolation):
    times = [T * k / count for k in range(count + 1)]
    keys = []
    previous = None
    for i, t in enumerate(times):
        q = np.asarray(fn(t if i < count else 0.0))
        if previous is not None and np.dot(q, previous) < 0:
            q = -q
        previous = q
        key = {"time": round(t, 6), "value": rounded(q)}
        if i == count:
            key["value"] = keys[0]["value"]
        if interpolation == "cubic":
            eps = 1e-5
            q0, q1 = np.asarray(fn(t - eps)), np.asarray(fn(t + eps))
            if np.dot(q0, q) < 0:
                q0 = -q0
            if np.dot(q1, q) < 0:
                q1 = -q1
            tangent = [float(round(v, 6)) + 0.0 for v in (q1 - q0) / (2 * eps)]
            if i == count:
                tangent = keys[0]["tangent_in"]
            key["tangent_in"] = tangent
            key["tangent_out"] = tangent
        keys.append(key)
    # align signs like the file expects (first key w >= 0, continuity)
    return keys


def channel(target, path, keys, pre="cycle", post="cycle", interpolation=None):
    entry = {"target": target, "path": path, "pre": pre, "post": post}
    if interpolation:
        entry["interpolation"] = interpolation
    entry["keys"] = keys
    return entry


def vec(v, digits=6):
    return [float(round(x, digits)) + 0.0 for x in v]


def walk():
    channels = [
        channel(
            "root",
            "translation",
            [
                {"time": 0.0, "value": [0.0, 0.0, 0.0], "out": "linear"},
                {"time": T, "value": [0.0, 0.0, STRIDE], "in": "linear"},
            ],
            pre="cycle_offset",
            post="cycle_offset",
        ),
    ]
    hips_keys = []
    for k, t in enumerate([0, 0.25, 0.5, 0.75, 1.0]):
        key = {"time": float(t), "value": vec(hips_channel.values[k])}
        if k == 0:
            key["out"] = "fixed"
            key["tangent_out"] = [0.0, 0.0, 0.0]
        elif k == 4:
            key["in"] = "fixed"
            key["tangent_in"] = [0.0, 0.0, 0.0]
        elif k in (1, 3):
            key["in"] = "clamped"
            key["out"] = "clamped"
        hips_keys.append(key)
    channels.append(channel("hips", "translation", hips_keys))
    channels.append(channel("hips", "rotation", rotation_keys(q_hips, N_ARM, "squad"), interpolation="squad"))
    channels.append(
        channel("torso", "rotation", rotation_keys(q_torso, N_ARM, "slerp"), interpolation="slerp")
    )
    channels.append(channel("head", "rotation", rotation_keys(q_head, N_ARM, "squad"), interpolation="squad"))
    for side in "LR":
        channels.append(
            channel(
                f"upper_arm.{side}",
                "rotation",
                rotation_keys(lambda t, s=side: q_upper_arm(t, s), N_ARM, "squad"),
                interpolation="squad",
            )
        )
        channels.append(
            channel(
                f"forearm.{side}",
                "rotation",
                rotation_keys(lambda t, s=side: q_forearm(t, s), N_ARM, "squad"),
                interpolation="squad",
            )
        )
    for side in "LR":
        channels.append(
            channel(
                f"thigh.{side}",
                "rotation",
                rotation_keys(lambda t, s=side: q_thigh(t, s), N_LEG, "cubic"),
                interpolation="cubic",
            )
        )
        channels.append(
            channel(
                f"shin.{side}",
                "rotation",
                rotation_keys(lambda t, s=side: q_shin(t, s), N_LEG, "cubic"),
                interpolation="cubic",
            )
        )
        channels.append(
            channel(
                f"foot.{side}",
                "rotation",
                rotation_keys(lambda t, s=side: q_foot(t, s), N_LEG, "cubic"),
                interpolation="cubic",
            )
        )
    return {"format": "player.clip", "version": 1, "name": "robot_walk", "channels": channels}


def write(document, path):
    lines = []
    head = {k: v for k, v in document.items() if k != "channels"}
    lines.append(json.dumps(head)[:-1] + ', "channels": [')
    chans = document["channels"]
    for i, ch in enumerate(chans):
        meta = {k: v for k, v in ch.items() if k != "keys"}
        body = ",\n    ".join(json.dumps(key) for key in ch["keys"])
        tail = "]}" + ("," if i < len(chans) - 1 else "")
        lines.append(f'  {json.dumps(meta)[:-1]}, "keys": [\n    {body}{tail}')
    Path(path).write_text("\n".join(lines) + "]}\n")


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    write(walk(), OUT / "robot_walk.clip.json")
    print("hips hi/lo", HI, LO)


def fixed_keys(pairs, interpolation):
    keys = []
    previous = None
    for t, q in pairs:
        q = np.asarray(q, dtype=float)
        if previous is not None and np.dot(q, previous) < 0:
            q = -q
        previous = q
        keys.append({"time": float(t), "value": rounded(q)})
    return keys


def wave():
    P = 3.0
    raised = lambda c: mul(rz(c), rx(-12.0))  # noqa: E731
    ident = [0.0, 0.0, 0.0, 1.0]
    arm = [
        (0.0, ident),
        (0.3, ident),
        (0.85, raised(-104)),
        (1.0, raised(-110)),
        (2.1, raised(-110)),
        (2.25, raised(-104)),
        (2.75, ident),
        (P, ident),
    ]
    fore = [
        (0.0, ident),
        (0.3, ident),
        (0.85, rz(-62)),
        (1.05, rz(-95)),
        (1.3, rz(-45)),
        (1.55, rz(-95)),
        (1.8, rz(-45)),
        (2.05, rz(-80)),
        (2.25, rz(-55)),
        (2.75, ident),
        (P, ident),
    ]
    head = [
        (0.0, ident),
        (0.6, ry(-20)),
        (1.45, mul(ry(-20), rz(12))),
        (1.85, ry(-20)),
        (2.5, ident),
        (P, ident),
    ]
    torso = [
        (0.0, ident),
        (0.3, ident),
        (0.9, mul(ry(-6), rz(-3))),
        (2.1, mul(ry(-6), rz(-3))),
        (2.75, ident),
        (P, ident),
    ]
    s = 1.012
    scale_keys = [
        {"time": 0.0, "value": [1.0, 1.0, 1.0], "out": "fixed", "tangent_out": [0.0, 0.0, 0.0]},
        {"time": 0.75, "value": [s, s, s], "in": "clamped", "out": "clamped"},
        {"time": 1.5, "value": [1.0, 1.0, 1.0], "in": "clamped", "out": "clamped"},
        {"time": 2.25, "value": [s, s, s], "in": "clamped", "out": "clamped"},
        {"time": P, "value": [1.0, 1.0, 1.0], "in": "fixed", "tangent_in": [0.0, 0.0, 0.0]},
    ]
    channels = [
        channel("upper_arm.R", "rotation", fixed_keys(arm, "squad"), interpolation="squad"),
        channel("forearm.R", "rotation", fixed_keys(fore, "squad"), interpolation="squad"),
        channel("head", "rotation", fixed_keys(head, "step"), interpolation="step"),
        channel("torso", "rotation", fixed_keys(torso, "squad"), interpolation="squad"),
        channel("torso", "scale", scale_keys),
    ]
    return {"format": "player.clip", "version": 1, "name": "robot_wave", "channels": channels}


write(wave(), OUT / "robot_wave.clip.json")
