"""BVH files of any skeleton: read, write as Axis Studio exports them, and forward kinematics for all frames.

Hierarchy: one or more ROOTs, JOINTs and End Sites, each joint with its OFFSET and CHANNELS (any subset of the three
position and three rotation channels, in any order). Units are kept as the file has them (cm for Axis Studio).
Conventions (docs/pnstudio.md): a joint's local rotation is the product of its rotation channels in the order
listed (intrinsic: `CHANNELS ... Yrotation Xrotation Zrotation` is R = Ry Rx Rz, scipy `from_euler("YXZ")`); a
position channel, where present, is the joint's translation on that axis in its parent's frame (it replaces the
OFFSET component, as Axis Neuron's and the CMU files' root channels are absolute positions). Errors name the file
and the line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.errors import file_error

POSITIONS = ("Xposition", "Yposition", "Zposition")
ROTATIONS = ("Xrotation", "Yrotation", "Zrotation")
CHANNEL_NAMES = POSITIONS + ROTATIONS


@dataclass
class Joint:
    name: str
    parent: int  # index in Bvh.joints, -1 for a root
    offset: np.ndarray  # (3,)
    channels: tuple[str, ...]
    end_site: np.ndarray | None = None  # the offset of its End Site, when it has one

    @property
    def rotation_order(self) -> str:
        """The axes of its rotation channels in order, e.g. 'YXZ'."""
        return "".join(c[0] for c in self.channels if c in ROTATIONS)


@dataclass
class Bvh:
    joints: list[Joint]
    frame_time: float  # s
    motion: np.ndarray  # (frames, channels) float64, the channels of all joints in file order
    path: str = "<bvh>"
    _starts: list[int] = field(init=False, repr=False)

    def __post_init__(self):
        self._starts = list(np.cumsum([0] + [len(j.channels) for j in self.joints])[:-1])

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    @property
    def offsets(self) -> np.ndarray:
        return np.array([j.offset for j in self.joints], dtype=np.float64).reshape(-1, 3)

    @property
    def frame_count(self) -> int:
        return int(self.motion.shape[0])

    @property
    def frame_rate(self) -> float:
        return 1.0 / self.frame_time

    @property
    def channel_count(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.path}: no joint {name!r}") from None

    def channels(self, joint: int | str) -> np.ndarray:
        """(frames, n) values of one joint's channels, in its channel order."""
        j = self.index(joint) if isinstance(joint, str) else joint
        s = self._starts[j]
        return self.motion[:, s:s + len(self.joints[j].channels)]


class _Tokens:
    """The hierarchy's tokens with the line each came from."""

    def __init__(self, lines: list[str], path: str):
        self.items = [(t, n) for n, line in enumerate(lines, 1) for t in line.split()]
        self.i = 0
        self.path = path

    def error(self, what: str, line: int | None = None):
        if line is None:
            line = self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1
        return file_error(self.path, f"line {line}: {what}")

    def peek(self) -> str | None:
        return self.items[self.i][0] if self.i < len(self.items) else None

    def next(self, what: str) -> tuple[str, int]:
        if self.i >= len(self.items):
            raise self.error(f"the file ends where {what} should be")
        self.i += 1
        return self.items[self.i - 1]

    def expect(self, word: str) -> int:
        t, n = self.next(repr(word))
        if t != word:
            raise self.error(f"expected {word!r}, found {t!r}", n)
        return n

    def number(self, what: str) -> float:
        t, n = self.next(what)
        try:
            return float(t)
        except ValueError:
            raise self.error(f"{what}: {t!r} is not a number", n) from None

    def integer(self, what: str) -> int:
        t, n = self.next(what)
        if not t.isdigit():
            raise self.error(f"{what}: {t!r} is not a count", n)
        return int(t)


def _offset(tok: _Tokens) -> np.ndarray:
    tok.expect("OFFSET")
    return np.array([tok.number("OFFSET x"), tok.number("OFFSET y"), tok.number("OFFSET z")])


def _joint(tok: _Tokens, joints: list[Joint], parent: int) -> None:
    _, line = tok.items[tok.i - 1]
    name, _ = tok.next("a joint name")
    tok.expect("{")
    me = len(joints)
    joint = Joint(name, parent, np.zeros(3), ())
    joints.append(joint)
    seen_offset = False
    while True:
        t = tok.peek()
        if t == "OFFSET":
            joint.offset, seen_offset = _offset(tok), True
        elif t == "CHANNELS":
            _, n_line = tok.next("CHANNELS")
            n = tok.integer("CHANNELS count")
            chans = tuple(tok.next(f"channel {k + 1} of {n}")[0] for k in range(n))
            bad = [c for c in chans if c not in CHANNEL_NAMES]
            if bad or len(set(chans)) != n:
                raise tok.error(f"joint {name!r}: channels {' '.join(chans)}: "
                                + (f"unknown {bad[0]!r}" if bad else "one named twice"), n_line)
            joint.channels = chans
        elif t == "JOINT":
            tok.next("JOINT")
            _joint(tok, joints, me)
        elif t == "End":
            tok.next("End")
            tok.expect("Site")
            tok.expect("{")
            if joint.end_site is not None:
                raise tok.error(f"joint {name!r} has a second End Site")
            joint.end_site = _offset(tok)
            tok.expect("}")
        elif t == "}":
            tok.next("}")
            break
        elif t is None:
            raise tok.error(f"joint {name!r} (line {line}) is not closed")
        else:
            raise tok.error(f"joint {name!r}: unexpected {t!r}")
    if not seen_offset:
        raise tok.error(f"joint {name!r} (line {line}) has no OFFSET")


def parse_bvh(text: str, path: str | Path = "<bvh>") -> Bvh:
    path = str(path)
    lines = text.splitlines()
    try:
        motion_line = next(i for i, ln in enumerate(lines) if ln.split()[:1] == ["MOTION"])
    except StopIteration:
        raise file_error(path, f"line {len(lines)}: no MOTION section") from None
    tok = _Tokens(lines[:motion_line], path)
    tok.expect("HIERARCHY")
    joints: list[Joint] = []
    while tok.peek() is not None:
        tok.expect("ROOT")
        _joint(tok, joints, -1)
    if not joints:
        raise file_error(path, f"line {motion_line + 1}: the hierarchy has no ROOT")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise file_error(path, f"joint name {dup!r} is used twice")

    head = [(n, ln.split()) for n, ln in enumerate(lines[motion_line + 1:], motion_line + 2) if ln.strip()]
    if len(head) < 2 or head[0][1][:1] != ["Frames:"] or head[1][1][:2] != ["Frame", "Time:"]:
        raise file_error(path, f"line {motion_line + 2}: MOTION must be followed by 'Frames: N' and 'Frame Time: T'")
    (frames_line, frames_tok), (time_line, time_tok) = head[0], head[1]
    if len(frames_tok) != 2 or not frames_tok[1].isdigit():
        raise file_error(path, f"line {frames_line}: 'Frames:' needs one count")
    try:
        frame_time = float(time_tok[2]) if len(time_tok) == 3 else float("nan")
    except ValueError:
        frame_time = float("nan")
    if not frame_time > 0:
        raise file_error(path, f"line {time_line}: 'Frame Time:' needs one positive number of seconds")
    frames = int(frames_tok[1])
    rows = head[2:]
    if len(rows) != frames:
        line = rows[-1][0] if rows else time_line
        raise file_error(path, f"line {line}: 'Frames: {frames}' (line {frames_line}) but {len(rows)} frame lines")
    channels = sum(len(j.channels) for j in joints)
    for n, values in rows:
        if len(values) != channels:
            raise file_error(path, f"line {n}: {len(values)} values, the hierarchy has {channels} channels")
    try:
        motion = np.array([v for _, values in rows for v in values], dtype=np.float64).reshape(frames, channels)
    except ValueError:
        for n, values in rows:
            for v in values:
                try:
                    float(v)
                except ValueError:
                    raise file_error(path, f"line {n}: {v!r} is not a number") from None
        raise
    return Bvh(joints, frame_time, motion, path)


def read_bvh(path: str | Path) -> Bvh:
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise file_error(path, f"cannot be read ({e.strerror})") from None
    return parse_bvh(text, path)


def format_bvh(bvh: Bvh, *, offset_decimals: int | None = 3, motion_decimals: int | None = 6) -> str:
    """BVH text as Axis Studio exports it: 4-space indents, OFFSET with 3 decimals, motion values "%f" each followed
    by one space, 'Frame Time' as short as it reads back exactly. Lines end with LF. A precision of None writes
    each number as short as it reads back exactly (a lossless round trip of any file)."""
    out = ["HIERARCHY"]
    children: dict[int, list[int]] = {}
    for i, j in enumerate(bvh.joints):
        children.setdefault(j.parent, []).append(i)
    fmt = repr if offset_decimals is None else f"{{:.{offset_decimals}f}}".format

    def offset(o, pad):
        out.append(pad + "OFFSET " + " ".join(fmt(float(x)) for x in o))

    def emit(i: int, depth: int):
        j = bvh.joints[i]
        pad = "    " * depth
        out.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.append(pad + "{")
        offset(j.offset, pad + "    ")
        out.append(f"{pad}    CHANNELS {len(j.channels)}" + "".join(" " + c for c in j.channels))
        for c in children.get(i, []):
            emit(c, depth + 1)
        if j.end_site is not None:
            out.extend([pad + "    End Site", pad + "    {"])
            offset(j.end_site, pad + "        ")
            out.append(pad + "    }")
        out.append(pad + "}")

    for r in children.get(-1, []):
        emit(r, 0)
    out.extend(["MOTION", f"Frames: {bvh.frame_count}", f"Frame Time: {float(bvh.frame_time)!r}"])
    value = (lambda x: repr(x) + " ") if motion_decimals is None else f"{{:.{motion_decimals}f}} ".format
    out.extend("".join(map(value, row.tolist())) for row in bvh.motion)
    return "\n".join(out) + "\n"


def write_bvh(bvh: Bvh, path: str | Path, **kwargs) -> None:
    Path(path).write_text(format_bvh(bvh, **kwargs))


@dataclass
class Pose:
    positions: np.ndarray  # (frames, joints, 3) global, file units
    rotations: np.ndarray  # (frames, joints, 3, 3) global
    end_sites: np.ndarray  # (frames, len(end_site_joints), 3) global
    end_site_joints: np.ndarray  # the joint each End Site hangs from


def _axis_rotations(axes: str, angles: np.ndarray) -> np.ndarray:
    """(F, 3, 3): product of rotations about `axes` in order (intrinsic), angles (F, len(axes)) in degrees."""
    if all(a != b for a, b in zip(axes, axes[1:])):
        return Rotation.from_euler(axes, angles, degrees=True).as_matrix().reshape(-1, 3, 3)
    out = np.broadcast_to(np.eye(3), (angles.shape[0], 3, 3))
    for k, a in enumerate(axes):  # a repeated axis in a row: scipy refuses it, multiply one by one
        out = out @ Rotation.from_euler(a, angles[:, k], degrees=True).as_matrix()
    return out


def local_transforms(bvh: Bvh, frames=slice(None)) -> tuple[np.ndarray, np.ndarray]:
    """(translations (F, J, 3), rotations (F, J, 3, 3)) of each joint in its parent's frame."""
    motion = bvh.motion[frames]
    f = motion.shape[0]
    trans = np.broadcast_to(bvh.offsets, (f, len(bvh.joints), 3)).copy()
    rots = np.broadcast_to(np.eye(3), (f, len(bvh.joints), 3, 3)).copy()
    groups: dict[str, list[tuple[int, list[int]]]] = {}
    for i, j in enumerate(bvh.joints):
        s = bvh._starts[i]
        for k, c in enumerate(j.channels):
            if c in POSITIONS:
                trans[:, i, POSITIONS.index(c)] = motion[:, s + k]
        cols = [s + k for k, c in enumerate(j.channels) if c in ROTATIONS]
        if cols:
            groups.setdefault(j.rotation_order, []).append((i, cols))
    for axes, members in groups.items():  # one scipy call per rotation order, all frames and joints at once
        idx = [i for i, _ in members]
        angles = motion[:, [c for _, cols in members for c in cols]].reshape(f, len(idx), len(axes))
        mats = _axis_rotations(axes, angles.reshape(-1, len(axes))).reshape(f, len(idx), 3, 3)
        rots[:, idx] = mats
    return trans, rots


def forward_kinematics(bvh: Bvh, frames=slice(None), scale: float = 1.0) -> Pose:
    """Global positions and rotations of every joint (and End Site) for the frames asked, in file units x scale."""
    trans, rots = local_transforms(bvh, frames)
    trans = trans * scale
    pos = np.empty_like(trans)
    glob = np.empty_like(rots)
    for i, j in enumerate(bvh.joints):  # parents come before their children in a BVH file
        if j.parent < 0:
            pos[:, i], glob[:, i] = trans[:, i], rots[:, i]
        else:
            p = j.parent
            pos[:, i] = pos[:, p] + np.einsum("fab,fb->fa", glob[:, p], trans[:, i])
            glob[:, i] = glob[:, p] @ rots[:, i]
    ends = np.array([i for i, j in enumerate(bvh.joints) if j.end_site is not None], dtype=np.int64)
    if ends.size:
        off = np.array([bvh.joints[i].end_site for i in ends]) * scale
        end_pos = pos[:, ends] + np.einsum("feab,eb->fea", glob[:, ends], off)
    else:
        end_pos = np.zeros((pos.shape[0], 0, 3))
    return Pose(pos, glob, end_pos, ends)
