"""The telemetry of one sample as CDR bytes, read back without rclpy, and counted against stamps.

Four messages per sample (docs/interfaces.md): ``sensor_msgs/JointState`` on ``wing/joint_states``
(h, α; ḣ, α̇; effort = −lift, moment), ``geometry_msgs/PointStamped`` on ``wing/phase`` (ξ, ξ', N),
``geometry_msgs/Vector3Stamped`` on ``wing/load_factor`` (z = N) and ``geometry_msgs/WrenchStamped``
on ``wing/aero_load`` (force.z = lift, torque.y = −moment, REP 103). The bytes are XCDR1 little
endian as rmw_fastrtps writes them (4-byte encapsulation header, then the payload with alignment
counted from the payload's start), padding zeroed, so a bag and a live stream hold the same bytes.

:class:`StampCounter` is the consumers' proof of losslessness: samples are ``t0 + k·dt``, so a
gap between consecutive stamps says how many were not received.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = [
    "ENCAPSULATION",
    "cdr_string",
    "StampCounter",
    "TelemetryCDR",
    "read_joint_state",
    "read_joint_states",
    "read_points",
    "read_point_stamped",
    "read_stamp",
    "read_stamps",
    "read_string",
]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_POINT = struct.Struct("<3d")


def _cdr_const(*parts) -> bytes:
    """CDR bytes of constant fields after a header stamp (payload offset 8): strings (uint32
    length with the NUL, the bytes, the NUL) and uint32s, each 4-aligned; zero-padded to 8."""
    b = bytearray(8)
    for p in parts:
        b += bytes(-len(b) % 4)
        if isinstance(p, str):
            data = p.encode() + b"\0"
            b += _U32.pack(len(data)) + data
        else:
            b += _U32.pack(p)
    b += bytes(-len(b) % 8)
    return bytes(b[8:])


class TelemetryCDR:
    """The four telemetry messages of a sample, one ``struct.pack`` each (about 1 µs, against
    about 25 µs for message setters and rclpy's serializer)."""

    def __init__(self):
        c = _cdr_const("", 2, "plunge", "pitch", 2)  # frame_id, name[2], len(position)
        self._js = struct.Struct(f"<4siI{len(c)}s2dI4x2dI4x2d")
        self._js_const = c
        self._phase_const = _cdr_const("phase_space")
        self._wing_const = _cdr_const("wing_ea")
        self._point = struct.Struct(f"<4siI{len(self._phase_const)}s3d")
        self._vector = struct.Struct(f"<4siI{len(self._wing_const)}s3d")
        self._wrench = struct.Struct(f"<4siI{len(self._wing_const)}s6d")

    def pack(self, sec, nsec, h, alpha, h_dot, alpha_rate, xi, xi_dot, N, lift, moment):
        """(JointState, PointStamped, Vector3Stamped, WrenchStamped) bytes of one sample."""
        H = ENCAPSULATION
        return (
            self._js.pack(H, sec, nsec, self._js_const, h, alpha, 2, h_dot, alpha_rate, 2,
                          -lift, moment),
            self._point.pack(H, sec, nsec, self._phase_const, xi, xi_dot, N),
            self._vector.pack(H, sec, nsec, self._wing_const, 0.0, 0.0, N),
            self._wrench.pack(H, sec, nsec, self._wing_const, 0.0, 0.0, lift, 0.0, -moment, 0.0),
        )  # fmt: skip

    def pack_gust(self, sec, nsec, w_g) -> bytes:
        """``geometry_msgs/Vector3Stamped`` of ``wing/gust``: z = w_g (m/s, upward), frame
        wing_ea (the reference strip)."""
        return self._vector.pack(ENCAPSULATION, sec, nsec, self._wing_const, 0.0, 0.0, w_g)

    def gust_rows(self, stamps_ns: np.ndarray, w_g: np.ndarray, out=None) -> np.ndarray:
        """:meth:`pack_gust` of many samples (the dtype of ``wing/load_factor``)."""
        sec, nsec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
        if out is None:
            out = np.zeros(len(sec), dtype=self.dtypes[2])
        out["enc"], out["sec"], out["nsec"] = ENCAPSULATION, sec, nsec
        out["const"] = self._wing_const
        out["v"][:, 2] = w_g
        return out

    def rows(self, stamps_ns: np.ndarray, v: np.ndarray, out=None) -> tuple[np.ndarray, ...]:
        """The same four messages for many samples at once: structured arrays (of
        :attr:`dtypes`) whose row i is byte for byte :meth:`pack` of sample i. ``v`` holds
        :meth:`pack`'s nine values as columns (h, α, ḣ, α̇, ξ, ξ', N, lift, moment); ``out``:
        four zeroed arrays to fill in place (e.g. views into a bag's records)."""
        sec, nsec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
        h, alpha, h_dot, alpha_rate, xi, xi_dot, N, lift, moment = np.asarray(v, dtype=float).T
        if out is None:
            out = [np.zeros(len(sec), dtype=d) for d in self.dtypes]
        js, point, vector, wrench = out
        consts = (self._js_const, self._phase_const, self._wing_const, self._wing_const)
        for a, const in zip((js, point, vector, wrench), consts, strict=True):
            a["enc"], a["sec"], a["nsec"], a["const"] = ENCAPSULATION, sec, nsec, const
        js["pos"] = np.column_stack([h, alpha])
        js["vel"] = np.column_stack([h_dot, alpha_rate])
        js["eff"] = np.column_stack([-lift, moment])
        js["n_vel"] = js["n_eff"] = 2
        point["v"] = np.column_stack([xi, xi_dot, N])
        vector["v"][:, 2] = N
        wrench["v"][:, 2], wrench["v"][:, 4] = lift, -moment
        return js, point, vector, wrench

    @property
    def dtypes(self) -> tuple[np.dtype, ...]:
        """Packed dtypes of the four messages, field for field the ``struct`` formats above."""

        def head(const: bytes) -> list:
            return [("enc", "V4"), ("sec", "<i4"), ("nsec", "<u4"), ("const", f"V{len(const)}")]

        f8 = "<f8"
        js = head(self._js_const) + [("pos", f8, (2,)), ("n_vel", "<u4"), ("pad1", "V4"),
                                     ("vel", f8, (2,)), ("n_eff", "<u4"), ("pad2", "V4"),
                                     ("eff", f8, (2,))]  # fmt: skip
        return (
            np.dtype(js),
            np.dtype(head(self._phase_const) + [("v", f8, (3,))]),
            np.dtype(head(self._wing_const) + [("v", f8, (3,))]),
            np.dtype(head(self._wing_const) + [("v", f8, (6,))]),
        )


def cdr_string(text: str) -> bytes:
    """A serialized std_msgs/String as the live nodes' publishers send it: CDR_LE, the length
    with the NUL, the UTF-8 bytes, the NUL, zeros to a multiple of 4 bytes."""
    data = text.encode() + b"\0"
    out = ENCAPSULATION + _U32.pack(len(data)) + data
    return out + bytes(-len(out) % 4)


def read_string(data: bytes) -> bytes:
    """The UTF-8 bytes of a serialized std_msgs/String (length-prefixed, NUL-terminated)."""
    (n,) = _U32.unpack_from(data, 4)
    return data[8 : 8 + max(n - 1, 0)]


def read_stamp(data: bytes) -> int:
    """The header stamp (ns) of a serialized stamped message."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def _after_string(data: bytes, off: int) -> int:
    """Offset (in the buffer) just past the CDR string at buffer offset ``off`` (4-aligned)."""
    off += (-(off - 4)) % 4
    (n,) = _U32.unpack_from(data, off)
    return off + 4 + n


def _align8(off: int) -> int:
    return off + (-(off - 4)) % 8


def read_point_stamped(data: bytes) -> tuple[int, float, float, float]:
    """(stamp ns, x, y, z) of a serialized PointStamped or Vector3Stamped (any frame_id)."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    x, y, z = _POINT.unpack_from(data, _align8(_after_string(data, 12)))
    return sec * 1_000_000_000 + nsec, x, y, z


def _doubles(data: bytes, off: int) -> tuple[tuple, int]:
    off += (-(off - 4)) % 4
    (n,) = _U32.unpack_from(data, off)
    off = _align8(off + 4) if n else off + 4
    return struct.unpack_from(f"<{n}d", data, off), off + 8 * n


def _same_layout(batch: list[bytes], prefix_end: int) -> np.ndarray | None:
    """The batch as an (n, length) byte matrix if every message has the first one's length and
    its bytes up to ``prefix_end`` but for the stamp (one publisher's fixed layout), else None."""
    n, length = len(batch), len(batch[0])
    if any(len(b) != length for b in batch):
        return None
    m = np.frombuffer(b"".join(batch), dtype=np.uint8).reshape(n, length)
    head = np.concatenate([m[:, :4], m[:, 12:prefix_end]], axis=1)
    return m if (head == head[0]).all() else None


def _column(m: np.ndarray, off: int, dtype: str, count: int = 1) -> np.ndarray:
    size = np.dtype(dtype).itemsize * count
    col = np.ascontiguousarray(m[:, off : off + size]).view(dtype)
    return col if count > 1 else col.ravel()


def _stamps(m: np.ndarray) -> np.ndarray:
    return _column(m, 4, "<i4").astype(np.int64) * 1_000_000_000 + _column(m, 8, "<u4")


def read_stamps(batch: list[bytes]) -> np.ndarray:
    """The header stamps (ns, int64) of many serialized stamped messages."""
    if batch and all(len(b) == len(batch[0]) for b in batch):
        m = np.frombuffer(b"".join(batch), dtype=np.uint8).reshape(len(batch), -1)
        return _stamps(m)
    return np.array([read_stamp(b) for b in batch], dtype=np.int64)


def read_points(batch: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """Many serialized PointStamped / Vector3Stamped at once: (stamps ns int64, (n, 3) x y z),
    read at fixed offsets when they share a layout (the simulator's), else one by one."""
    if not batch:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    off = _align8(_after_string(batch[0], 12))
    m = _same_layout(batch, off)
    if m is None:
        rows = [read_point_stamped(b) for b in batch]
        return np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1:] for r in rows])
    return _stamps(m), _column(m, off, "<f8", 3)


def read_joint_states(batch: list[bytes], i_plunge: int = 0, i_pitch: int = 1):
    """Many serialized JointStates at once: (stamps ns, α = position[pitch], effort (n, 2) as
    [plunge, pitch]), the joints found by name in the first message (``i_*`` if unnamed); at
    fixed offsets when they share a layout (the simulator's), else one by one. Messages without
    those joints give NaN."""
    empty = np.zeros(0)
    if not batch:
        return np.zeros(0, dtype=np.int64), empty, np.zeros((0, 2))
    _, names, pos, _, eff = read_joint_state(batch[0])
    ip = names.index("pitch") if "pitch" in names else i_pitch
    ih = names.index("plunge") if "plunge" in names else i_plunge
    n_joints = len(pos)
    fixed = len(eff) == n_joints and n_joints > max(ip, ih)
    names_end, seqs = _joint_offsets(batch[0])
    m = _same_layout(batch, names_end) if fixed else None
    if m is not None:  # and the same number of positions, velocities and efforts in each
        counts = np.column_stack([_column(m, c, "<u4") for c, _ in seqs])
        m = m if (counts == counts[0]).all() else None
    if m is None:
        t, a, e = [], [], []
        for b in batch:
            stamp, nm, p, _, ef = read_joint_state(b)
            jp = nm.index("pitch") if "pitch" in nm else i_pitch
            jh = nm.index("plunge") if "plunge" in nm else i_plunge
            t.append(stamp)
            a.append(p[jp] if len(p) > jp else np.nan)
            e.append([ef[jh], ef[jp]] if len(ef) > max(jh, jp) else [np.nan, np.nan])
        return np.array(t, dtype=np.int64), np.array(a, dtype=float), np.array(e, dtype=float)
    (_, p_off), _, (_, e_off) = seqs
    P = _column(m, p_off, "<f8", n_joints).reshape(-1, n_joints)
    E = _column(m, e_off, "<f8", n_joints).reshape(-1, n_joints)
    return _stamps(m), P[:, ip].copy(), np.column_stack([E[:, ih], E[:, ip]])


def _joint_offsets(data: bytes) -> tuple[int, list[tuple[int, int]]]:
    """(end of the names, [(offset of the count, offset of the doubles)] of position, velocity
    and effort) of a serialized JointState."""
    off = _after_string(data, 12)
    off += (-(off - 4)) % 4
    (count,) = _U32.unpack_from(data, off)
    off += 4
    for _ in range(count):
        off = _after_string(data, off)
    names_end, seqs = off, []
    for _ in range(3):  # position, velocity, effort
        off += (-(off - 4)) % 4
        (n,) = _U32.unpack_from(data, off)
        start = _align8(off + 4) if n else off + 4
        seqs.append((off, start))
        off = start + 8 * n
    return names_end, seqs


def read_joint_state(data: bytes) -> tuple[int, tuple[str, ...], tuple, tuple, tuple]:
    """(stamp ns, names, positions, velocities, efforts) of a serialized JointState."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    off = _after_string(data, 12)
    off += (-(off - 4)) % 4
    (count,) = _U32.unpack_from(data, off)
    off += 4
    names = []
    for _ in range(count):
        off += (-(off - 4)) % 4
        (n,) = _U32.unpack_from(data, off)
        names.append(data[off + 4 : off + 3 + n].decode("utf-8", "replace"))
        off += 4 + n
    pos, off = _doubles(data, off)
    vel, off = _doubles(data, off)
    eff, off = _doubles(data, off)
    return sec * 1_000_000_000 + nsec, tuple(names), pos, vel, eff


class StampCounter:
    """Samples received against the samples their stamps say were sent (``t0 + k·dt``).

    ``missing`` counts the samples skipped between consecutive stamps; a stamp earlier than the
    previous one starts a new run (a restarted or reset stream: counted in ``restarts``), an
    equal one is a repeat. ``lost_fraction`` = missing / (received + missing) never exceeds 1.
    """

    def __init__(self, dt_ns: int | None = None):
        self.dt_ns = dt_ns
        self.received = 0
        self.missing = 0
        self.repeated = 0
        self.restarts = 0
        self.last_ns: int | None = None

    def add(self, stamp_ns: int) -> int:
        """Count one stamp; returns the number of samples missing just before it."""
        self.received += 1
        last, self.last_ns = self.last_ns, stamp_ns
        if last is None:
            return 0
        if stamp_ns == last:
            self.repeated += 1
            return 0
        if stamp_ns < last:
            self.restarts += 1
            return 0
        if not self.dt_ns:
            return 0
        gap = (stamp_ns - last + self.dt_ns // 2) // self.dt_ns - 1
        if gap > 0:
            self.missing += gap
        return max(gap, 0)

    @property
    def lost_fraction(self) -> float:
        total = self.received + self.missing
        return self.missing / total if total else 0.0

    def add_many(self, stamps_ns: np.ndarray) -> None:
        """Count many stamps in order, as :meth:`add` one after the other would."""
        t = np.asarray(stamps_ns, dtype=np.int64)
        if t.size == 0:
            return
        prev = np.concatenate([[t[0] if self.last_ns is None else self.last_ns], t[:-1]])
        d = t - prev
        if self.last_ns is None:
            d = d[1:]
        self.received += int(t.size)
        self.repeated += int(np.count_nonzero(d == 0))
        self.restarts += int(np.count_nonzero(d < 0))
        if self.dt_ns:
            pos = d[d > 0]
            self.missing += int(np.maximum((pos + self.dt_ns // 2) // self.dt_ns - 1, 0).sum())
        self.last_ns = int(t[-1])

    def as_dict(self, prefix: str = "") -> dict[str, int]:
        return {
            f"{prefix}received": self.received,
            f"{prefix}lost": self.missing,
            f"{prefix}repeated": self.repeated,
            f"{prefix}restarts": self.restarts,
        }
