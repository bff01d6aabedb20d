"""Compiling the numba loops before the first frame, and saying so when that takes a while.

numba compiles each loop on its first call and caches the machine code on disk: the first run
after installing spends 10 s or so compiling, later runs load the cache in well under a
second. ``warm_up`` runs every loop once on tiny inputs through the real classes (so with the
argument types real use passes) and reports, once a second has gone by, that it is compiling.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from player.animation.binding import PoseBinding
from player.animation.channel import Channel
from player.animation.clip import Clip, Track
from player.animation.rotation_channel import RotationChannel
from player.animation.sampler import Sampler
from player.animation.skeleton import Skeleton
from player.animation.world_kernel import PARALLEL_FROM

#: Seconds of warming up after which ``notify`` is told that compiling is going on.
NOTICE_AFTER = 1.0
NOTICE = "compiling the animation loops (once after installing, about 10 s)..."

_done = False


def _tiny_clip() -> Clip:
    """A clip with every kind of block: a shared key track, and channels keyed alone."""
    shared = np.array([0.0, 0.5, 1.0])
    turn = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.6, 0.8], [0.0, 0.6, 0.0, 0.8]])
    return Clip(
        "warm-up",
        [
            Track("a", "translation", Channel(shared, np.zeros((3, 3)))),
            Track("a", "rotation", RotationChannel(shared, turn)),
            Track("b", "translation", Channel([0.0, 2.0], np.ones((2, 3)))),
            Track("b", "rotation", RotationChannel([0.0, 0.7], turn[:2], interpolation="step")),
            Track("b", "scale", Channel([0.0, 1.5], np.ones((2, 3)), post="cycle_offset")),
            Track("b", "weights", Channel([0.0, 1.0], [[0.0, 1.0], [1.0, 0.0]])),
        ],
    )


def warm_up(notify: Callable[[str], None] | None = None, after: float = NOTICE_AFTER) -> None:
    """Compile (or load from numba's cache) every sampling and hierarchy loop, once per process.

    ``notify(NOTICE)`` is called from a timer thread if this is still running ``after`` seconds
    in, so a user waiting on a first run learns why.
    """
    global _done
    if _done:
        return
    timer = threading.Timer(after, notify, (NOTICE,)) if notify is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        clip = _tiny_clip()
        skeleton = Skeleton(["a", "b"], [-1, 0])
        binding = PoseBinding(skeleton, clip.compile(), strict=False)
        for count in (2, PARALLEL_FROM):  # the serial and the parallel hierarchy loop
            sampler = Sampler(clip, count)
            times = np.linspace(-1.0, 3.0, count)
            for mode in ("sequential", "random"):
                pose = sampler.sample(times, mode)
            binding.gl_matrices(pose, base=np.eye(4))
            binding.world_matrices(pose)
        _done = True
    finally:
        if timer is not None:
            timer.cancel()
