"""Byte mutations of valid files for the fuzz tests: replace, delete, insert or truncate at a
fraction of the length, with noise bytes drawn by the caller's strategy."""

from __future__ import annotations

from hypothesis import strategies as st

KINDS = ("replace", "delete", "insert", "truncate")


def mutation(noise: st.SearchStrategy[bytes]) -> st.SearchStrategy[tuple[str, float, bytes]]:
    """One mutation: its kind, where (0..1 of the length) and the noise bytes it uses."""
    return st.tuples(st.sampled_from(KINDS), st.floats(0, 1), noise)


def mutated(data: bytes, mutations: list[tuple[str, float, bytes]]) -> bytes:
    """``data`` with each mutation applied in turn."""
    for kind, where, noise in mutations:
        at = int(where * len(data))
        if kind == "replace":
            data = data[:at] + noise + data[at + len(noise) :]
        elif kind == "delete":
            data = data[:at] + data[at + len(noise) + 1 :]
        elif kind == "insert":
            data = data[:at] + noise + data[at:]
        else:
            data = data[:at]
    return data
