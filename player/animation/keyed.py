"""What every keyframe channel shares: per-key arrays, key editing, modes, evaluation entry."""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import Any

import numpy as np

from player.animation.rules import Extrapolation
from player.animation.validation import as_key_times, as_time, one_time
from player.errors import InvalidArgumentError, TimeRangeError


class WordedRefusal(InvalidArgumentError):
    """A refusal that a channel's ``_derive`` words itself, naming the field and key at fault:
    ``KeyedChannel._rebuild`` passes it on as it is instead of its general overflow message."""


def frozen(array: np.ndarray) -> np.ndarray:
    """``array`` made read-only with the array that owns its memory: a channel replaces its
    arrays and never edits them in place, and a view of a writable owner could be made
    writable again (``setflags(write=True)``)."""
    owner = array
    while isinstance(owner.base, np.ndarray):
        owner = owner.base
    owner.setflags(write=False)
    array.setflags(write=False)
    return array


def read_only(array: np.ndarray) -> np.ndarray:
    """A read-only view of a channel's (frozen) array, so callers cannot edit its keys behind
    its back, not even by making the view writable."""
    view = frozen(array).view()
    view.setflags(write=False)
    return view


#: What a span's rate 1/dt is multiplied by at most in its evaluation data: a rotation's angular
#: velocity is its log (at most π/2 long) times 1/dt. Keys closer than this allows are refused.
SPAN_RATE_BOUND = 4.0


def too_close(times: np.ndarray) -> np.ndarray:
    """Per span of increasing key ``times``: True where the keys are so close that the span
    arithmetic (up to ``SPAN_RATE_BOUND / dt``) overflows."""
    with np.errstate(all="ignore"):
        return ~np.isfinite(SPAN_RATE_BOUND / np.diff(times))


def refuse_too_close(times: np.ndarray, field: str = "time", noun: str = "key") -> None:
    """``InvalidArgumentError`` (``field``, at the later key) where increasing ``times`` are
    ``too_close``: the keys a channel is given, the samples a fitter is (whose spans would
    overflow into NaN tangents)."""
    close = too_close(times)
    if close.any():
        key = int(np.argmax(close)) + 1
        gap = float(times[key] - times[key - 1])
        raise InvalidArgumentError(f"{noun} times {gap:g} apart: 1/(t1 - t0) overflows", field=field, key=key)


class KeyedChannel:
    """Base of ``Channel`` and ``RotationChannel``: SoA keys kept sorted, rebuilt on change.

    Subclasses name their per-key arrays in ``_per_key`` (``_times`` first), implement
    ``_derive()`` (recompute tangents/coefficients) and ``_packed()`` (one-channel group).
    """

    _per_key: tuple[str, ...] = ("_times",)
    #: Derived arrays that must come out finite (checked after every rebuild).
    _derived: tuple[str, ...] = ()
    _times: np.ndarray

    def _init_modes(self, pre: str | Extrapolation, post: str | Extrapolation) -> None:
        self._pre = Extrapolation.parse(pre, "extrapolation mode (pre)", "pre")
        self._post = Extrapolation.parse(post, "extrapolation mode (post)", "post")
        self.revision = 0

    def _rebuild(self) -> None:
        """Recompute derived data after any change and drop cached evaluation data.

        Keys so large that the curve arithmetic overflows raise ``InvalidArgumentError``; an
        edit that would cause it is undone, so the channel stays as it was.
        """
        try:
            try:
                with np.errstate(all="ignore"):
                    self._derive()
                finite = all(np.all(np.isfinite(getattr(self, name))) for name in self._derived)
            except InvalidArgumentError as failure:  # the curve maths refused a non-finite intermediate
                if isinstance(failure, WordedRefusal):  # the channel said what is wrong itself
                    raise
                finite = False
            if not finite:
                refuse_too_close(self._times)  # the keys' spacing, not their values
                raise InvalidArgumentError(
                    "key values or times too large: the curve arithmetic overflows", field="value"
                )
        except InvalidArgumentError:
            previous = getattr(self, "_last_good", None)
            if previous is not None:  # undo the edit; the previous keys derived fine
                for name, value in previous.items():
                    setattr(self, name, value)
                with np.errstate(all="ignore"):
                    self._derive()
            raise
        # Per-key arrays are replaced, never edited in place: keeping references is a snapshot.
        for name in (*self._per_key, *self._derived):
            frozen(getattr(self, name))
        self._last_good = {name: getattr(self, name) for name in (*self._per_key, "_pre", "_post")}
        self.revision += 1
        self.__dict__.pop("data", None)
        self.__dict__.pop("_pack", None)

    def _derive(self) -> None:
        raise NotImplementedError

    def _packed(self) -> Any:
        raise NotImplementedError

    @cached_property
    def _pack(self) -> Any:
        """This channel alone as a packed group, so it evaluates with the sampler's code."""
        return self._packed()

    # -- keys and modes -------------------------------------------------------------------
    @property
    def key_count(self) -> int:
        """Number of keys."""
        return len(self._times)

    @property
    def times(self) -> np.ndarray:
        """Key times (K,), strictly increasing."""
        return read_only(self._times)

    @property
    def start(self) -> float:
        """Time of the first key."""
        return float(self._times[0])

    @property
    def end(self) -> float:
        """Time of the last key."""
        return float(self._times[-1])

    @property
    def pre(self) -> str:
        """Extrapolation mode before the first key."""
        return self._pre.label

    @pre.setter
    def pre(self, mode: str | Extrapolation) -> None:
        self._pre = Extrapolation.parse(mode, "extrapolation mode (pre)", "pre")
        self._rebuild()

    @property
    def post(self) -> str:
        """Extrapolation mode after the last key."""
        return self._post.label

    @post.setter
    def post(self, mode: str | Extrapolation) -> None:
        self._post = Extrapolation.parse(mode, "extrapolation mode (post)", "post")
        self._rebuild()

    # -- editing --------------------------------------------------------------------------
    def _check_index(self, index: int) -> int:
        """``index`` as a key index in range (negative counts from the end); not a bool, float
        or text (``remove_key(True)`` removed key 1)."""
        if isinstance(index, bool) or not isinstance(index, int | np.integer):
            raise InvalidArgumentError(f"a key index is a whole number, got {index!r}", field="index")
        if not -self.key_count <= index < self.key_count:
            raise InvalidArgumentError(
                f"key index {index} out of range ({self.key_count} keys)", field="index", key=int(index)
            )
        return int(index) % self.key_count

    def _insert_row(self, time: float, row: dict[str, np.ndarray]) -> int:
        """Insert one key's entries (``row`` maps per-key array names to values) in time order."""
        when = one_time(time)
        if np.any(self._times == when):
            raise InvalidArgumentError(f"a key already exists at t={when!r}", field="time")
        index = int(np.searchsorted(self._times, when))
        row = {"_times": np.float64(when), **row}
        for name in self._per_key:
            setattr(self, name, np.insert(getattr(self, name), index, row[name], axis=0))
        self._rebuild()
        return index

    def _set_entry(self, name: str, index: int, entry: object) -> None:
        """Replace one key's entry of the per-key array ``name`` (arrays are never edited in place)."""
        array = getattr(self, name).copy()
        array[index] = entry
        setattr(self, name, array)

    def remove_key(self, index: int) -> None:
        """Remove key ``index``; the last remaining key cannot be removed."""
        index = self._check_index(index)
        if self.key_count == 1:
            raise InvalidArgumentError("cannot remove the only key of a channel", field="index")
        for name in self._per_key:
            setattr(self, name, np.delete(getattr(self, name), index, axis=0))
        self._rebuild()

    def move_key(self, index: int, time: float) -> None:
        """Move key ``index`` to ``time``; it may not reach or pass a neighbouring key."""
        index = self._check_index(index)
        times = self._times.copy()
        times[index] = one_time(time)
        self._times = as_key_times(times)
        self._rebuild()

    # -- evaluation and comparison --------------------------------------------------------
    def _evaluate_with(
        self, method: Callable[[np.ndarray], np.ndarray], t: object, shape: tuple[int, ...]
    ) -> np.ndarray:
        """Run a packed evaluator on flattened times; the result is ``t.shape + shape``."""
        times = as_time(t)
        try:
            flat = method(times.reshape(-1, 1))[:, 0, :]
        except TimeRangeError as failure:
            raise failure.at(times) from None
        return flat.reshape(times.shape + shape)

    def _same_keys(self, other: KeyedChannel, exclude: tuple[str, ...] = ()) -> bool:
        """True when both have the same modes and identical per-key arrays (but ``exclude``)."""
        return (
            type(self) is type(other)
            and self._pre == other._pre
            and self._post == other._post
            and all(
                np.array_equal(getattr(self, n), getattr(other, n)) for n in self._per_key if n not in exclude
            )
        )

    __hash__ = None  # type: ignore[assignment]
