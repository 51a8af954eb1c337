"""Compose a transform tree (tf, Foxglove FrameTransforms) to its root: pure numpy, no I/O.

A skeleton published as a tree (``head`` under ``neck`` under ``torso`` ..., each transform relative to
its parent, as tf and Foxglove SDK users publish it) gives, per reading, a local pose: translation
(metres) and unit quaternion ``(x, y, z, w)`` of the child frame in its parent frame. ``compose`` turns
every reading into the child frame's pose in the tree's root frame (the sensor frame: a parent that is
never a child), so the reader matches joint names on root-frame positions as for a flat skeleton.

Which parent reading a reading hangs from: the parent frame's latest reading in a message at or before
the reading's *horizon* (the last message of the tracker frame the reading belongs to: the parent sent in
the same frame, even after the child; for whole-frame messages, the same message), else the parent's
static transform (``/tf_static``, latched: message index -1, at every time), else, if the parent is never
a child anywhere, the root itself (identity). A reading whose chain does not reach a root (the parent not
yet published, a cycle, a quaternion of zero length or a non-finite value on the way) is not resolved:
its position is NaN and ``resolved`` is False. Work is vectorised over readings; the loop runs once per
tree level (the chain depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Composed:
    """Per reading: position in the root frame ``(K, 3)`` (NaN where not resolved), the root's name id
    (``-1`` where not resolved) and whether the chain reached a root."""

    positions: np.ndarray
    root: np.ndarray
    resolved: np.ndarray


def quaternion_matrices(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices ``(K, 3, 3)`` of quaternions ``(K, 4)`` ``(x, y, z, w)``, normalised, and which
    quaternions are usable (finite, of non-zero length)."""
    norm = np.linalg.norm(q, axis=1)
    ok = np.isfinite(norm) & (norm > 1e-9)
    unit = np.where(ok[:, None], q / np.where(ok, norm, 1.0)[:, None], [0.0, 0.0, 0.0, 1.0])
    x, y, z, w = unit.T
    m = np.empty((q.shape[0], 3, 3))
    m[:, 0, 0] = 1 - 2 * (y * y + z * z)
    m[:, 0, 1] = 2 * (x * y - z * w)
    m[:, 0, 2] = 2 * (x * z + y * w)
    m[:, 1, 0] = 2 * (x * y + z * w)
    m[:, 1, 1] = 1 - 2 * (x * x + z * z)
    m[:, 1, 2] = 2 * (y * z - x * w)
    m[:, 2, 0] = 2 * (x * z - y * w)
    m[:, 2, 1] = 2 * (y * z + x * w)
    m[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return m, ok


def compose(child: np.ndarray, parent: np.ndarray, local: np.ndarray, message: np.ndarray,
            horizon: np.ndarray) -> Composed:
    """Root-frame poses of ``K`` readings: ``child``, ``parent`` frame name ids ``(K,)`` (int), ``local``
    ``(K, 7)`` translation and quaternion ``(x, y, z, w)``, ``message`` ``(K,)`` the message index of each
    (-1: a static transform), ``horizon`` ``(K,)`` the last message its parent may come from."""
    child = np.asarray(child, dtype=np.int64)
    parent = np.asarray(parent, dtype=np.int64)
    local = np.asarray(local, dtype=np.float64).reshape(-1, 7)
    count = child.size
    rotation, usable = quaternion_matrices(local[:, 3:])
    usable &= np.isfinite(local[:, :3]).all(axis=1)
    # The parent's reading: latest of that frame name in a message <= horizon (static ones at -1).
    span = int(max(message.max(initial=-1), horizon.max(initial=-1))) + 2
    keys = child * span + (np.asarray(message, dtype=np.int64) + 1)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    at = np.searchsorted(sorted_keys, parent * span + (np.asarray(horizon, dtype=np.int64) + 1), side="right") - 1
    candidate = order[np.clip(at, 0, max(count - 1, 0))] if count else np.zeros(0, np.int64)
    found = (at >= 0) & (child[candidate] == parent) if count else np.zeros(0, bool)
    is_root = ~found & ~np.isin(parent, child)
    up = np.where(found, candidate, -1)

    world_r = np.full((count, 3, 3), np.nan)
    world_t = np.full((count, 3), np.nan)
    root = np.full(count, -1, dtype=np.int64)
    done = np.zeros(count, dtype=bool)
    start = is_root & usable
    world_r[start], world_t[start], root[start], done[start] = rotation[start], local[start, :3], parent[start], True
    while True:
        ready = ~done & found & usable
        ready[ready] = done[up[ready]]
        if not ready.any():
            break
        above = up[ready]
        world_r[ready] = world_r[above] @ rotation[ready]
        world_t[ready] = np.einsum("kij,kj->ki", world_r[above], local[ready, :3]) + world_t[above]
        root[ready] = root[above]
        done[ready] = True
    return Composed(np.where(done[:, None], world_t, np.nan), np.where(done, root, -1), done)
