"""The HIL wire format: little-endian UDP datagrams, pure encode/decode.

Every datagram starts with a 24-byte header (``struct`` format ``<4sBBHIdHH``):

====== ===== ======= ==========================================================
offset bytes type    field
====== ===== ======= ==========================================================
0      4     char[4] magic ``b"UVMS"``
4      1     uint8   protocol version (:data:`VERSION`)
5      1     uint8   message type (:data:`HELLO`, :data:`MEASUREMENT`, ...)
6      2     uint16  flags (per message type)
8      4     uint32  sequence number: the control step k
12     8     float64 sample time t_k, s
20     2     uint16  n: DOF count
22     2     uint16  m: actuator command count (commands, hellos; 0 otherwise)
====== ===== ======= ==========================================================

The payload per type is documented in ``docs/hil.md`` and in the ``encode_*``
functions below. :func:`decode` raises :class:`ProtocolError` (only that) for
any datagram that is not exactly one well-formed message; :func:`try_decode`
returns ``(None, reason)`` instead, which is what the receive loops use so a
malformed, truncated or foreign datagram is dropped and counted, never fatal.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass, field

import numpy as np

MAGIC = b"UVMS"
VERSION = 1
HEADER = struct.Struct("<4sBBHIdHH")

HELLO, MEASUREMENT, COMMAND, REFUSE, BYE = 1, 2, 3, 4, 5
TYPE_NAMES = {
    HELLO: "hello",
    MEASUREMENT: "measurement",
    COMMAND: "command",
    REFUSE: "refuse",
    BYE: "bye",
}

#: hello roles and plant modes
ROLE_CONTROLLER, ROLE_PLANT = 1, 2
MODE_NONE, MODE_LOCKSTEP, MODE_REALTIME = 0, 1, 2
MODE_NAMES = {MODE_NONE: "none", MODE_LOCKSTEP: "lockstep", MODE_REALTIME: "realtime"}

#: measurement flags
MEAS_TRUTH = 0x1  # the true ζ, ξ follow the measured ones (a simulated plant)
MEAS_FINAL = 0x2  # the state after the last step; measured values are NaN
#: per-entry validity bits of a measurement
VALID, HELD = 0x1, 0x2

#: bye status codes
BYE_COMPLETE, BYE_FAILED, BYE_INTERRUPTED = 0, 1, 2
BYE_STATUS = {BYE_COMPLETE: "complete", BYE_FAILED: "failed", BYE_INTERRUPTED: "interrupted"}

HELLO_FIXED = struct.Struct("<BBHdQ32s")  # role, mode, reserved, T, n_steps, model hash
MAX_TEXT = 4096


class ProtocolError(ValueError):
    """A datagram that is not one well-formed message of this protocol."""


@dataclass(frozen=True)
class Hello:
    role: int
    mode: int
    T: float
    n_steps: int
    model_hash: bytes
    dof_names: tuple[str, ...]
    n_act: int
    seq: int = 0
    t: float = 0.0


@dataclass(frozen=True)
class Measurement:
    seq: int
    t: float
    zeta: np.ndarray  # measured ζ, NaN where not measured
    xi: np.ndarray  # measured ξ
    valid: np.ndarray  # (2n,) uint8: VALID, HELD bits for ζ then ξ
    truth: tuple[np.ndarray, np.ndarray] | None = None
    final: bool = False


@dataclass(frozen=True)
class Command:
    seq: int
    t: float
    tau: np.ndarray  # generalized force the plant is to apply (τ applied), N / N·m
    tau_cmd: np.ndarray  # the controller's output τ(k) (volts for volt-commanded drives)
    actuators: np.ndarray  # (m,) per-actuator commands (thrusts N, drive volts V), for hardware


@dataclass(frozen=True)
class Refuse:
    text: str
    seq: int = 0
    t: float = 0.0


@dataclass(frozen=True)
class Bye:
    status: int
    text: str
    seq: int = 0
    t: float = 0.0


@dataclass
class Counters:
    """Datagrams dropped on receipt, by reason."""

    malformed: int = 0
    duplicate: int = 0
    out_of_order: int = 0
    unexpected: int = 0
    reasons: dict = field(default_factory=dict)

    def drop(self, kind: str, reason: str = "") -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        if reason:
            key = reason.split(":")[0][:80]
            self.reasons[key] = self.reasons.get(key, 0) + 1

    def as_dict(self) -> dict:
        return {
            "malformed": self.malformed,
            "duplicate": self.duplicate,
            "out_of_order": self.out_of_order,
            "unexpected": self.unexpected,
            "reasons": dict(self.reasons),
        }


def model_hash(plant) -> bytes:
    """sha256 of the plant's packed parameters and DOF names: the same model on both sides."""
    h = hashlib.sha256()
    for buf in plant.packed:
        h.update(np.ascontiguousarray(buf).tobytes())
    h.update("\0".join(plant.dof_names).encode())
    return h.digest()


def _header(mtype: int, flags: int, seq: int, t: float, n: int, m: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, mtype, flags, seq & 0xFFFFFFFF, float(t), n, m)


def _f8(a) -> bytes:
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def encode_hello(h: Hello) -> bytes:
    """Header (m = actuator count) + role u8, mode u8, reserved u16, T f64, steps u64,
    model hash 32 bytes, then per DOF name: length u8 + UTF-8 bytes."""
    if len(h.model_hash) != 32:
        raise ValueError("model_hash must be 32 bytes (sha256)")
    names = b"".join(bytes([len(b)]) + b for b in (nm.encode("utf-8")[:255] for nm in h.dof_names))
    body = HELLO_FIXED.pack(h.role, h.mode, 0, float(h.T), int(h.n_steps), h.model_hash)
    return _header(HELLO, 0, h.seq, h.t, len(h.dof_names), h.n_act) + body + names


def encode_measurement(seq, t, zeta, xi, valid, truth=None, final=False) -> bytes:
    """Header (m = 0) + measured ζ (n f64), measured ξ (n f64), validity (2n u8), and
    with flag MEAS_TRUTH the true ζ, ξ (2n f64)."""
    n = len(zeta)
    flags = (MEAS_TRUTH if truth is not None else 0) | (MEAS_FINAL if final else 0)
    parts = [
        _header(MEASUREMENT, flags, seq, t, n, 0),
        _f8(zeta),
        _f8(xi),
        np.ascontiguousarray(valid, dtype=np.uint8).tobytes(),
    ]
    if truth is not None:
        parts += [_f8(truth[0]), _f8(truth[1])]
    return b"".join(parts)


def encode_command(seq, t, tau, tau_cmd, actuators=()) -> bytes:
    """Header (m = actuator count) + τ applied (n f64), τ(k) (n f64), actuators (m f64)."""
    act = np.asarray(actuators, dtype=float).ravel()
    return b"".join(
        (_header(COMMAND, 0, seq, t, len(tau), act.size), _f8(tau), _f8(tau_cmd), _f8(act))
    )


def _text(s: str) -> bytes:
    return s.encode("utf-8")[:MAX_TEXT]


def encode_refuse(text: str, seq: int = 0, t: float = 0.0) -> bytes:
    """Header (n = m = 0) + UTF-8 text (the rest of the datagram)."""
    return _header(REFUSE, 0, seq, t, 0, 0) + _text(text)


def encode_bye(status: int, text: str = "", seq: int = 0, t: float = 0.0) -> bytes:
    """Header (n = m = 0, flags = status code) + UTF-8 text."""
    return _header(BYE, status, seq, t, 0, 0) + _text(text)


def _floats(data: bytes, off: int, count: int) -> np.ndarray:
    return np.frombuffer(data, dtype="<f8", count=count, offset=off).astype(float)


def decode(data: bytes):
    """One message from a datagram; raises :class:`ProtocolError` for anything else."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise ProtocolError(f"not bytes: {type(data).__name__}")
    data = bytes(data)
    if len(data) < HEADER.size:
        raise ProtocolError(f"truncated: {len(data)} bytes, the header alone is {HEADER.size}")
    magic, version, mtype, flags, seq, t, n, m = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic: {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}, this side speaks {VERSION}")
    body = len(data) - HEADER.size
    off = HEADER.size
    if mtype == MEASUREMENT:
        truth = bool(flags & MEAS_TRUTH)
        want = 16 * n + 2 * n + (16 * n if truth else 0)
        if m != 0 or body != want or flags & ~(MEAS_TRUTH | MEAS_FINAL):
            raise ProtocolError(
                f"measurement length: {body} payload bytes for n = {n}, "
                f"m = {m}, flags = {flags:#x}; expected {want} with m = 0"
            )
        block = _floats(data, off, 2 * n)
        zeta, xi = block[:n], block[n:]
        valid = np.frombuffer(data, np.uint8, 2 * n, off + 16 * n).copy()
        tr = None
        if truth:
            tb = _floats(data, off + 18 * n, 2 * n)
            tr = (tb[:n], tb[n:])
            if not np.isfinite(tb).all():
                raise ProtocolError("measurement: non-finite true state")
        return Measurement(seq, t, zeta, xi, valid, tr, bool(flags & MEAS_FINAL))
    if mtype == COMMAND:
        want = 16 * n + 8 * m
        if body != want or flags:
            raise ProtocolError(
                f"command length: {body} payload bytes for n = {n}, m = {m}; expected {want}"
            )
        block = _floats(data, off, 2 * n + m)  # one copy; the three are views of it
        tau, tau_cmd, act = block[:n], block[n : 2 * n], block[2 * n :]
        if not (np.isfinite(tau).all() and np.isfinite(act).all()):
            raise ProtocolError("command: non-finite generalized force or actuator value")
        return Command(seq, t, tau, tau_cmd, act)
    if mtype == HELLO:
        if body < HELLO_FIXED.size:
            raise ProtocolError(f"hello truncated: {body} payload bytes")
        role, mode, _, T, steps, mh = HELLO_FIXED.unpack_from(data, off)
        if role not in (ROLE_CONTROLLER, ROLE_PLANT) or mode not in MODE_NAMES:
            raise ProtocolError(f"hello: role {role} / mode {mode} unknown")
        o = off + HELLO_FIXED.size
        names = []
        for _ in range(n):
            if o >= len(data):
                raise ProtocolError(f"hello truncated in the DOF names ({len(names)} of {n})")
            ln = data[o]
            if o + 1 + ln > len(data):
                raise ProtocolError("hello truncated in a DOF name")
            try:
                names.append(data[o + 1 : o + 1 + ln].decode("utf-8"))
            except UnicodeDecodeError as exc:
                raise ProtocolError(f"hello: DOF name not UTF-8 ({exc.reason})") from None
            o += 1 + ln
        if o != len(data):
            raise ProtocolError(f"hello: {len(data) - o} bytes after the DOF names")
        if not (np.isfinite(T) and T > 0):
            raise ProtocolError(f"hello: period T = {T!r} s")
        return Hello(role, mode, T, steps, mh, tuple(names), m, seq, t)
    if mtype in (REFUSE, BYE):
        if n or m or (mtype == REFUSE and flags) or (mtype == BYE and flags not in BYE_STATUS):
            raise ProtocolError(f"{TYPE_NAMES[mtype]}: n = {n}, m = {m}, flags = {flags}")
        text = data[off:].decode("utf-8", errors="replace")
        return Refuse(text, seq, t) if mtype == REFUSE else Bye(flags, text, seq, t)
    raise ProtocolError(f"unknown message type {mtype}")


def try_decode(data) -> tuple[object | None, str]:
    """``(message, "")`` or ``(None, reason)``; never raises."""
    try:
        return decode(data), ""
    except ProtocolError as exc:
        return None, str(exc)


def validity(zeta_m, xi_m, prev: np.ndarray | None) -> np.ndarray:
    """Per-entry flags: VALID where finite, HELD where equal to the previous sample's value
    (a held reading, a slow sensor between updates, or a dropout replaced by the last)."""
    v = np.concatenate([zeta_m, xi_m])
    fin = np.isfinite(v)
    flags = fin.astype(np.uint8) * VALID
    if prev is not None:
        flags |= ((v == prev) & fin).astype(np.uint8) * HELD
    return flags
