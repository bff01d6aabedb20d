"""Checks of a file's node hierarchy before a ``Skeleton`` is built from it: cycles and depth.

One pass over the parent links (iterative, each node visited once), so a cycle (a node that is
its own ancestor) or an absurdly deep chain is reported as what it is, never as a
``RecursionError``, and never costs time quadratic in the number of nodes.
"""

from __future__ import annotations

from collections.abc import Sequence

#: Deepest hierarchy (levels, the roots being level 1) the loaders accept. Real skeletons and
#: scene graphs are a few dozen levels deep; the limit keeps the per-level work of building
#: and posing a skeleton bounded.
MAX_DEPTH = 4096


def hierarchy_problem(parents: Sequence[int]) -> tuple[int, str] | None:
    """None when the parent links (-1 for roots) form trees at most ``MAX_DEPTH`` levels deep.

    Otherwise (node, reason): the first node found on a cycle, or the first node too deep.
    Parent indices must already be in range.
    """
    count = len(parents)
    depth = [0] * count  # 0 unknown, -1 on the path being walked, else the node's level
    for start in range(count):
        if depth[start]:
            continue
        path = []
        node = start
        while node != -1 and depth[node] == 0:
            depth[node] = -1
            path.append(node)
            node = parents[node]
        if node != -1 and depth[node] == -1:
            cycle = path[path.index(node) :]
            shown = " -> ".join(str(member) for member in [*cycle[:8], node])
            if len(cycle) > 8:
                shown = " -> ".join(str(member) for member in cycle[:8]) + f" -> ... ({len(cycle)} nodes)"
            return node, f"node {node} is its own ancestor (a cycle of parents: {shown})"
        level = 0 if node == -1 else depth[node]
        if level + len(path) > MAX_DEPTH:
            return path[0], (
                f"node {path[0]} is {level + len(path)} levels deep: the hierarchy is more than "
                f"{MAX_DEPTH} levels deep"
            )
        for member in reversed(path):
            level += 1
            depth[member] = level
    return None
