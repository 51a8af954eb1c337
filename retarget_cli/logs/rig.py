"""A human skeleton's joints found by structure: the tracker's joints in any joint hierarchy.

Pure numpy, no I/O. ``find_roles(parents, rest_positions, motion=None)`` takes a tree of named joints
(a BVH hierarchy, a tf tree: ``parents[name]`` is the parent's name, ``None`` for a root) and where the
joints are (``rest_positions[name]``: ``(3,)``, any unit and axes; ``motion[name]``: ``(F, 3)`` over
frames in the same coordinates, optional) and returns a ``RoleMap``: which joint plays each tracker
joint of ``session.SKELETON_JOINTS`` (``head``, ``neck``, ``torso``, ``left_shoulder`` ...), the spine,
the clavicles, the body's up direction and notes on what was skipped.

How the body is found (names are only hints, for left and right):

1. Small branches are pruned: at a joint with two or more children, a child whose subtree reaches
   less than ``SMALL_BRANCH`` of the tree's longest leaf-to-leaf path (fingers, toes, eyes, jaw,
   head-top sites) is dropped. What remains ends in limbs: each leaf's *chain* runs up to the first
   joint where another kept branch leaves (its *hub*).
2. Arms and legs are the two pairs of chains of similar length from one hub (or hubs close along the
   spine); the legs are the longer pair (path lengths, whatever the pose), or, where the two pairs are
   within 10 % and the tree is rooted on the spine (BVH at the hips), the pair whose hub is nearer the
   root. A tree rooted at an extremity (a tf tree from a hand) is first re-rooted at its centre. No
   pair of chains from a spine, one chain in two halves, or a lone limb beside the only pair (one arm
   and two legs) is "no human skeleton found" (``NotHuman``).
3. The spine is the tree path from the legs' hub (the root if there are no legs) to the arms' hub.
   ``torso`` is its joint nearest half way along it; ``neck`` is the first joint of the head chain that
   is a distinct point from the arms' hub (CMU's ``Neck``, at OFFSET 0 0 0 from ``Spine1``, is
   skipped for ``Neck1``), else the arms' hub itself; ``head`` the head chain's last joint.
4. Along an arm: joints at the same point as the previous one (zero-length bones: CMU's and PFNN's
   ``LeftShoulder`` at ``Spine1``) are skipped, and so are in-line joints (twist bones such as
   MakeHuman's ``upperarm02``: the bones before and after stay within ``INLINE_DEG`` of one line in
   every frame) unless the motion never bends the arm at all. Short trailing bones (a hand's or a
   foot's end) are dropped. Then the wrist is the chain's end, the elbow the joint before it and the
   shoulder (upper-arm root) the one before that; joints before the shoulder are the clavicle. So
   CMU's two layouts both come out right (``LeftShoulder`` is the clavicle in one, the upper arm in
   the other): structure decides, not the name. Legs likewise: foot (ankle), knee, hip.
5. Left and right: from names (``Left``, ``L_``, ``_L``, ``.L``, ``lShldr``, ``lcollar`` ...); where
   names do not tell, from geometry: forward from the feet's toes (or +Z, BVH's convention) and
   ``left = up x forward``.
6. Up (``RoleMap.up``): the median over frames (else the rest pose) of the direction from the
   spine's bottom to the neck (the head when the neck is the spine's bottom): from the body, never
   from a zero-rotation pose. (``logs/bvh.py`` places its actor by the body frame's own torso-to-neck.)

Coordinates are whatever the caller's are; nothing here assumes Y or Z up.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import RetargetError
from ..session import SKELETON_JOINTS

#: A branch reaching less than this fraction of the tree's longest leaf-to-leaf path is pruned.
SMALL_BRANCH = 0.15
#: Joints this close to the previous one (a fraction of the longest path) are the same point.
SAME_POINT = 0.005
#: A joint whose bones stay within this angle of one line in every frame is in-line (a twist bone).
INLINE_DEG = 6.0
#: A trailing bone shorter than this fraction of its chain's longest bone is a hand's or foot's end.
SHORT_END = 0.4
#: Two chains pair as left and right when their lengths agree within this ratio.
PAIR_RATIO = 1.35
#: A lone joint above the arms' hub farther than this many upper arms from the shoulders' midpoint is
#: the head (a neck base lies near the shoulders' line, a head's joint about half an upper arm above).
HEAD_ABOVE_SHOULDERS = 0.3
MAX_MOTION_FRAMES = 240  # frames sampled for in-line bones and the up direction


class NotHuman(RetargetError):
    """The hierarchy is not a human body (no two arm chains from a spine)."""


@dataclass(frozen=True)
class RoleMap:
    """Which joint of the hierarchy plays each tracker joint.

    - ``joints``: tracker joint (every name of ``SKELETON_JOINTS``) -> the hierarchy's joint name, or
      ``None`` where the body has none (a rig without a head, legs or a hand).
    - ``spine``: the spine's joints from the bottom (hips) to the arms' hub (chest).
    - ``clavicles``: ``{"left": [...], "right": [...]}``, joints between the chest and the upper arm.
    - ``up``: ``(3,)`` unit vector in the input's coordinates, spine bottom to neck (or head).
    - ``notes``: one line each on what was skipped or inferred (zero-length and twist bones, sides).
    """

    joints: dict[str, str | None]
    spine: tuple[str, ...] = ()
    clavicles: dict[str, tuple[str, ...]] = field(default_factory=dict)
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    notes: tuple[str, ...] = ()


def find_roles(parents: Mapping[str, str | None], rest_positions: Mapping[str, np.ndarray],
               motion: Mapping[str, np.ndarray] | None = None) -> RoleMap:
    """The tracker joints of the human body in the tree ``parents`` (see the module docstring).

    ``parents``: joint -> parent joint (``None`` for a root; one root). ``rest_positions``: joint ->
    ``(3,)`` (the rest pose, or a median pose for a tracker); ``motion``: joint -> ``(F, 3)``, the same
    joints over frames (optional: it tells twist bones from a straight elbow and gives the up
    direction). Raises ``NotHuman`` when no two arm chains hang from a spine.
    """
    return _Finder(parents, rest_positions, motion).run()


# ----------------------------------------------------------------------------- side from names

_PART = (r"(collar|clavicle|shldr|shoulder|uparm|upperarm|arm|forearm|loarm|lowerarm|elbow|wrist|hand|"
         r"buttock|thigh|upleg|upperleg|hip|shin|leg|loleg|lowerleg|knee|ankle|foot|toe|heel|finger|thumb|eye)")
_SIDE_PATTERNS = {
    "left": (re.compile(r"left", re.I), re.compile(r"(^|[^a-z])l([^a-z]|$)", re.I),
             re.compile(r"^l(?=[A-Z])"), re.compile(r"^L(?=[A-Z][a-z])"), re.compile(r"^l" + _PART, re.I)),
    "right": (re.compile(r"right", re.I), re.compile(r"(^|[^a-z])r([^a-z]|$)", re.I),
              re.compile(r"^r(?=[A-Z])"), re.compile(r"^R(?=[A-Z][a-z])"), re.compile(r"^r" + _PART, re.I)),
}


def side_of_name(name: str) -> str | None:
    """``"left"``, ``"right"`` or ``None`` from a joint name (a ``namespace:`` prefix dropped)."""
    bare = name.rsplit(":", 1)[-1]
    found = {side for side, patterns in _SIDE_PATTERNS.items() if any(p.search(bare) for p in patterns)}
    return found.pop() if len(found) == 1 else None


# ----------------------------------------------------------------------------- the finder


@dataclass
class _Chain:
    joints: list[int]  # from the hub's child to the leaf
    hub: int

    def length(self, rest: np.ndarray, hub_point: bool = True) -> float:
        points = ([self.hub] if hub_point else []) + self.joints
        return float(np.linalg.norm(np.diff(rest[points], axis=0), axis=1).sum())


class _Finder:
    def __init__(self, parents: Mapping[str, str | None], rest: Mapping[str, np.ndarray],
                 motion: Mapping[str, np.ndarray] | None) -> None:
        self.names = list(parents)
        index = {n: k for k, n in enumerate(self.names)}
        self.index = index
        self.parent = [-1 if parents[n] is None else index.get(parents[n], -1) for n in self.names]
        self.children: list[list[int]] = [[] for _ in self.names]
        for k, p in enumerate(self.parent):
            if p >= 0:
                self.children[p].append(k)
        self.rest = np.array([np.asarray(rest[n], float).reshape(3) for n in self.names]).reshape(-1, 3)
        self.motion = None
        if motion is not None:
            stacked = np.stack([np.asarray(motion[n], float) for n in self.names], axis=1)  # (F, N, 3)
            step = max(1, stacked.shape[0] // MAX_MOTION_FRAMES)
            self.motion = stacked[::step]
        self.notes: list[str] = []
        self.zero_length: list[str] = []  # joints skipped at their parent's point
        self.twist: list[str] = []  # in-line joints skipped
        roots = [k for k, p in enumerate(self.parent) if p < 0]
        self.root = roots[0] if roots else 0
        if len(self.children[self.root]) <= 1 and len(self.names) > 2:
            self._reroot(self._centre())  # a tree rooted at an extremity (a tf tree from a hand)
        self.scale = self._longest_path()

    def _centre(self) -> int:
        """The joint whose farthest joint (in bones) is nearest: on the spine of a body."""
        best, centre = None, self.root
        for start in range(len(self.names)):
            seen, frontier, hops = {start}, [start], 0
            while frontier:
                frontier = [n for k in frontier for n in self._neighbours(k) if n not in seen]
                seen.update(frontier)
                hops += 1 if frontier else 0
            if best is None or hops < best:
                best, centre = hops, start
        return centre

    def _reroot(self, root: int) -> None:
        parent = [-1] * len(self.names)
        seen, stack = {root}, [root]
        while stack:
            k = stack.pop()
            for n in self._neighbours(k):
                if n not in seen:
                    seen.add(n)
                    parent[n] = k
                    stack.append(n)
        self.parent, self.root = parent, root
        self.children = [[] for _ in self.names]
        for k, p in enumerate(parent):
            if p >= 0:
                self.children[p].append(k)

    # ---- geometry of the tree

    def _bone(self, k: int) -> float:
        p = self.parent[k]
        return 0.0 if p < 0 else float(np.linalg.norm(self.rest[k] - self.rest[p]))

    def _longest_path(self) -> float:
        """The longest leaf-to-leaf path (rest bone lengths): the tree's size, for every threshold."""
        depth = [0.0] * len(self.names)  # longest path down from each joint
        best = 0.0
        for k in reversed(self._order()):
            downs = sorted((depth[c] + self._bone(c) for c in self.children[k]), reverse=True)
            depth[k] = downs[0] if downs else 0.0
            best = max(best, sum(downs[:2]))
        self.reach = depth
        return best if best > 0 else 1.0

    def _order(self) -> list[int]:
        order, stack = [], [self.root]
        while stack:
            k = stack.pop()
            order.append(k)
            stack.extend(self.children[k])
        return order

    def _kept_order(self) -> list[int]:
        """The joints left after pruning, parents first."""
        order, stack = [], [self.root]
        while stack:
            k = stack.pop()
            order.append(k)
            stack.extend(self._kept_children(k))
        return order

    def _kept_children(self, k: int) -> list[int]:
        kids = self.children[k]
        if len(kids) < 2:
            return kids
        return [c for c in kids if self.reach[c] + self._bone(c) >= SMALL_BRANCH * self.scale]

    # ---- structure

    def run(self) -> RoleMap:
        chains = self._chains()
        arms, legs, head_chain = self._limbs(chains)
        arm_hubs = {c.hub for c in arms}
        spine = self._spine(legs, arms)
        sides = self._sides(arms, legs, spine)
        roles: dict[str, str | None] = {j: None for j in SKELETON_JOINTS}
        clavicles: dict[str, tuple[str, ...]] = {}
        hub = spine[-1]
        for chain in arms:
            side = sides[id(chain)]
            points = self._significant(chain, "arm")
            if len(points) < 3:
                raise NotHuman(f"no human skeleton found: the arm from {self.names[chain.hub]} has fewer than "
                               "two bones (shoulder, elbow, wrist)")
            shoulder, elbow, wrist = points[-3:]
            roles[f"{side}_shoulder"], roles[f"{side}_elbow"], roles[f"{side}_hand"] = (
                self.names[shoulder], self.names[elbow], self.names[wrist])
            clavicles[side] = tuple(self.names[k] for k in chain.joints[:chain.joints.index(shoulder)])
        for chain in legs:
            side = sides[id(chain)]
            points = self._significant(chain, "leg")
            for role, k in zip(("foot", "knee", "hip"), reversed(points[1:])):
                roles[f"{side}_{role}"] = self.names[k]
        shoulders = [self.rest[self.index[roles[f"{s}_shoulder"]]] for s in ("left", "right")]
        upper_arm = float(np.mean([np.linalg.norm(self.rest[self.index[roles[f"{s}_elbow"]]] - self.rest[self.index[roles[f"{s}_shoulder"]]])
                                   for s in ("left", "right")]))
        neck, head = self._neck_and_head(hub, head_chain, (shoulders[0] + shoulders[1]) / 2, upper_arm)
        roles["neck"] = self.names[neck]
        roles["head"] = None if head is None else self.names[head]
        roles["torso"] = self.names[self._torso(spine, neck)]
        up = self._up(spine[0], head if neck == spine[0] and head is not None else neck)
        if self.zero_length:
            self.notes.insert(0, f"zero-length bones skipped: {', '.join(self.zero_length)}")
        if self.twist:
            self.notes.insert(0, f"in-line (twist) bones skipped: {', '.join(self.twist)}")
        if len(arm_hubs) > 1:
            self.notes.append("the arms hang from different spine joints: "
                              + ", ".join(self.names[h] for h in sorted(arm_hubs)))
        return RoleMap(roles, tuple(self.names[k] for k in spine), clavicles, up, tuple(self.notes))

    def _chains(self) -> list[_Chain]:
        """Each kept leaf's chain up to its hub (the first joint where another kept branch leaves)."""
        chains = []
        for k in self._kept_order():
            if self._kept_children(k):
                continue
            joints = [k]
            while self.parent[joints[-1]] >= 0 and len(self._kept_children(self.parent[joints[-1]])) == 1:
                joints.append(self.parent[joints[-1]])
            hub = self.parent[joints[-1]]
            if hub < 0:  # the whole tree is one chain
                continue
            chains.append(_Chain(joints[::-1], hub))
        return chains

    def _depth(self, k: int) -> int:
        depth = 0
        while self.parent[k] >= 0:
            k, depth = self.parent[k], depth + 1
        return depth

    def _limbs(self, chains: list[_Chain]) -> tuple[list[_Chain], list[_Chain], _Chain | None]:
        """Arms (a pair), legs (a pair or none) and the head's chain (or none)."""
        lengths = {id(c): c.length(self.rest) for c in chains}
        pairs = []
        for i, a in enumerate(chains):
            for b in chains[i + 1:]:
                la, lb = lengths[id(a)], lengths[id(b)]
                if min(la, lb) <= 0 or max(la, lb) / min(la, lb) > PAIR_RATIO:
                    continue
                if a.hub != b.hub and not (self._on_path(a.hub, b.hub) and self._hub_gap(a.hub, b.hub) < 0.1 * self.scale):
                    continue
                pairs.append((a, b))
        if not pairs:
            raise NotHuman(f"no human skeleton found (no two arm chains from a spine among {len(self.names)} joints; "
                           f"{len(chains)} limb chains)")
        # A human has at most two limb pairs: the pair whose hub is deeper in the tree is the arms,
        # unless both share a hub (then the longer pair is the legs).
        pairs.sort(key=lambda p: -(lengths[id(p[0])] + lengths[id(p[1])]))
        used: set[int] = set()
        disjoint = []
        for a, b in pairs:
            if id(a) in used or id(b) in used:
                continue
            used.update((id(a), id(b)))
            disjoint.append((a, b))
        disjoint = disjoint[:2]
        if len(disjoint) == 1:
            arms, legs = list(disjoint[0]), []
            pair = (lengths[id(arms[0])] + lengths[id(arms[1])]) / 2
            lone = [c for c in chains if id(c) not in used and lengths[id(c)] >= 0.5 * pair]
            hub = arms[0].hub
            if arms[1].hub == hub and len(self._neighbours(hub)) < 3:  # two halves of one chain
                raise NotHuman("no human skeleton found (no two arm chains from a spine: one chain, "
                               f"{len(self.names)} joints)")
            if lone:  # a limb without a partner (one arm and two legs): not a body we can read
                raise NotHuman(f"no human skeleton found (no two arm chains from a spine: the chain to "
                               f"{self.names[lone[0].joints[-1]]} has no partner)")
        else:
            (a1, b1), (a2, b2) = disjoint
            # Legs are longer than arms (hip to ankle against clavicle to wrist, path lengths whatever
            # the pose); pairs are sorted longer first. Only where the two are within 10 % does the
            # rooting decide: a tree rooted on the spine (BVH at the hips) has the legs' hub nearer.
            d1, d2 = self._depth(a1.hub) + self._depth(b1.hub), self._depth(a2.hub) + self._depth(b2.hub)
            long1, long2 = lengths[id(a1)] + lengths[id(b1)], lengths[id(a2)] + lengths[id(b2)]
            close = long1 < 1.1 * long2
            if close and d1 != d2 and self.root in self._path(a1.hub, a2.hub):
                legs, arms = ([a1, b1], [a2, b2]) if d1 < d2 else ([a2, b2], [a1, b1])
            else:
                legs, arms = [a1, b1], [a2, b2]
        arm_hub = self._arm_hub(arms, legs)
        head = self._head_chain(arms, arm_hub, legs)
        return arms, legs, head

    def _arm_hub(self, arms: list[_Chain], legs: list[_Chain]) -> int:
        """The arms' hub farther from the legs (or from the root without legs) when the two differ."""
        start = legs[0].hub if legs else self.root
        return max((c.hub for c in arms), key=lambda h: len(self._path(start, h)))

    def _neighbours(self, k: int) -> list[int]:
        return self.children[k] + ([self.parent[k]] if self.parent[k] >= 0 else [])

    def _head_chain(self, arms: list[_Chain], hub: int, legs: list[_Chain]) -> _Chain | None:
        """The neck and head: from the arms' hub into its largest other branch (pruned or not: a head
        is small beside the limbs; not the spine down to the legs), on while a joint leads on to one
        joint; a joint branching again (into a jaw, eyes, a head-top site) is the head. The tree may
        be rooted anywhere (a tf tree rooted at the head walks up its parents)."""
        starts = {c.joints[0] for c in arms}
        down = self._path(hub, legs[0].hub if legs else self.root)
        spine_side = down[1] if len(down) > 1 else -1
        others = [k for k in self._neighbours(hub) if k not in starts and k != spine_side]
        if not others:
            return None
        k = max(others, key=lambda c: self._branch_size(c, hub))
        joints, came = [k], hub
        while True:
            onward = [n for n in self._neighbours(joints[-1]) if n != came]
            if len(onward) != 1:
                break
            came = joints[-1]
            joints.append(onward[0])
        return _Chain(joints, hub)

    def _branch_size(self, k: int, came: int) -> float:
        """How far the branch entered at ``k`` from ``came`` reaches (its longest path away from ``came``)."""
        if self.parent[k] == came:
            return self.reach[k] + self._bone(k)
        return float(np.linalg.norm(self.rest[k] - self.rest[came])) + self.scale  # towards the root: the rest of the tree

    def _on_path(self, a: int, b: int) -> bool:
        return self._below(a, b, inclusive=True) or self._below(b, a, inclusive=True)

    def _below(self, k: int, ancestor: int, inclusive: bool = False) -> bool:
        """``k`` is in the subtree of ``ancestor``."""
        if inclusive and k == ancestor:
            return True
        while self.parent[k] >= 0:
            k = self.parent[k]
            if k == ancestor:
                return True
        return False

    def _hub_gap(self, a: int, b: int) -> float:
        return float(np.linalg.norm(self.rest[a] - self.rest[b]))

    def _path(self, a: int, b: int) -> list[int]:
        """The tree path from joint ``a`` to joint ``b``."""
        up_a = [a]
        while self.parent[up_a[-1]] >= 0:
            up_a.append(self.parent[up_a[-1]])
        up_b = [b]
        while up_b[-1] not in up_a and self.parent[up_b[-1]] >= 0:
            up_b.append(self.parent[up_b[-1]])
        meet = up_b[-1]
        return up_a[:up_a.index(meet) + 1] + up_b[:-1][::-1]

    def _spine(self, legs: list[_Chain], arms: list[_Chain]) -> list[int]:
        bottom = legs[0].hub if legs else self.root
        top = max((c.hub for c in arms), key=self._depth)
        spine = self._distinct(self._path(bottom, top))
        if len(spine) > 1 and spine[-1] != top:  # the arms' hub at its parent's point: keep the hub's name
            spine[-1] = top
        return spine

    def _distinct(self, joints: list[int]) -> list[int]:
        """``joints`` without those at the same point as the one kept before them (zero-length bones)."""
        kept: list[int] = []
        for k in joints:
            if kept and np.linalg.norm(self.rest[k] - self.rest[kept[-1]]) < SAME_POINT * self.scale:
                continue
            kept.append(k)
        return kept

    def _torso(self, spine: list[int], neck: int) -> int:
        below = [k for k in spine if np.linalg.norm(self.rest[k] - self.rest[neck]) >= SAME_POINT * self.scale]
        if not below:
            return spine[0]
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.rest[spine], axis=0), axis=1))])
        half = along[-1] / 2
        return min(below, key=lambda k: abs(along[spine.index(k)] - half))

    def _neck_and_head(self, hub: int, chain: _Chain | None, shoulders: np.ndarray, upper_arm: float) -> tuple[int, int | None]:
        if chain is None:
            return hub, None
        points = [k for k in chain.joints if np.linalg.norm(self.rest[k] - self.rest[hub]) >= SAME_POINT * self.scale]
        skipped = [self.names[k] for k in chain.joints[:chain.joints.index(points[0])]] if points else []
        self.zero_length += skipped
        if not points:
            return hub, None
        if len(points) == 1:
            # One joint above the hub: a head (well above the shoulders' line: the arms hang from the
            # neck) or a neck whose End Site is the head top (Daz/Poser's ``neck``, near that line).
            if np.linalg.norm(self.rest[points[0]] - shoulders) > HEAD_ABOVE_SHOULDERS * upper_arm:
                return hub, points[0]
            return points[0], None
        return points[0], points[-1]

    # ---- along a limb

    def _significant(self, chain: _Chain, kind: str) -> list[int]:
        """The limb's defining points: the hub, then the chain without zero-length, in-line and trailing
        short bones (see the module docstring)."""
        points = self._distinct([chain.hub] + chain.joints)
        skipped_zero = [self.names[k] for k in [chain.hub] + chain.joints if k not in points]
        self.zero_length += skipped_zero
        bones = np.linalg.norm(np.diff(self.rest[points], axis=0), axis=1)
        while len(points) > 3 and bones[-1] < SHORT_END * bones.max():
            points, bones = points[:-1], bones[:-1]
        inline = [k for i, k in enumerate(points[1:-1], start=1) if self._in_line(points[i - 1], k, points[i + 1])]
        if inline and len(points) - len(inline) >= 4:  # the hub + shoulder, elbow, wrist remain
            self.twist += [self.names[k] for k in inline]
            points = [k for k in points if k not in inline]
        elif inline and len(points) - len(inline) < 4 and len(points) > 4:
            points = self._split_by_length(points, inline)
        return points

    def _in_line(self, a: int, b: int, c: int) -> bool:
        frames = self.rest[None] if self.motion is None else self.motion
        first, second = frames[:, b] - frames[:, a], frames[:, c] - frames[:, b]
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.sum(first * second, axis=1) / (np.linalg.norm(first, axis=1) * np.linalg.norm(second, axis=1))
        cos = cos[np.isfinite(cos)]
        return bool(cos.size) and bool(np.all(cos > math.cos(math.radians(INLINE_DEG))))

    def _split_by_length(self, points: list[int], inline: list[int]) -> list[int]:
        """A limb that never bends (a T-pose clip): keep the hub, the last bend point and the wrist,
        and as elbow the in-line joint that makes the upper arm about 1.1 times the forearm."""
        fixed = [k for k in points if k not in inline]
        wrist = points[-1]
        shoulder = fixed[-2] if len(fixed) >= 3 else points[1]
        start, end = points.index(shoulder), len(points) - 1
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.rest[points], axis=0), axis=1))])
        candidates = points[start + 1:end]
        if not candidates:
            return points
        elbow = min(candidates, key=lambda k: abs(math.log(max(along[points.index(k)] - along[start], 1e-12)
                                                         / max(along[end] - along[points.index(k)], 1e-12) / 1.1)))
        return points[:start + 1] + [elbow, wrist]

    # ---- sides and up

    def _sides(self, arms: list[_Chain], legs: list[_Chain], spine: list[int]) -> dict[int, str]:
        sides: dict[int, str] = {}
        for pair in (arms, legs):
            if not pair:
                continue
            votes = [self._name_side(c) for c in pair]
            if set(votes) == {"left", "right"}:
                sides.update({id(c): v for c, v in zip(pair, votes)})
                continue
            up = self._up(spine[0], spine[-1])
            forward = self._forward(legs, up)
            left = np.cross(up, forward)
            a, b = pair
            lateral = (self.rest[a.joints[-1]] - self.rest[b.joints[-1]]) @ left
            sides[id(a)], sides[id(b)] = ("left", "right") if lateral >= 0 else ("right", "left")
            self.notes.append(f"left and right of {self.names[a.joints[0]]} and {self.names[b.joints[0]]} "
                              "told from geometry (names do not say)")
        return sides

    def _name_side(self, chain: _Chain) -> str | None:
        votes = [side_of_name(self.names[k]) for k in chain.joints]
        left, right = votes.count("left"), votes.count("right")
        return "left" if left > right else "right" if right > left else None

    def _forward(self, legs: list[_Chain], up: np.ndarray) -> np.ndarray:
        """The body's forward: from the ankles to the toes where the legs have toes, else +Z."""
        for chain in legs:
            points = self._distinct([chain.hub] + chain.joints)
            if len(points) >= 5:
                toe = self.rest[points[-1]] - self.rest[points[-2]]
                toe -= (toe @ up) * up
                if np.linalg.norm(toe) > 1e-9:
                    return toe / np.linalg.norm(toe)
        guess = np.array([0.0, 0.0, 1.0])
        guess = guess - (guess @ up) * up
        if np.linalg.norm(guess) < 1e-6:
            guess = np.array([1.0, 0.0, 0.0]) - up[0] * up
        return guess / np.linalg.norm(guess)

    def _up(self, bottom: int, top: int) -> np.ndarray:
        if self.motion is not None:
            rise = np.nanmedian(self.motion[:, top] - self.motion[:, bottom], axis=0)
        else:
            rise = self.rest[top] - self.rest[bottom]
        if not np.all(np.isfinite(rise)) or np.linalg.norm(rise) == 0:
            rise = self.rest[top] - self.rest[bottom]
        norm = np.linalg.norm(rise)
        return rise / norm if norm > 0 else np.array([0.0, 0.0, 1.0])
