"""The HIL wire format: round trips, refusals, and a fuzzed parser that never raises."""

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uvms.hil import protocol as P

NAMES = ("x", "y", "z", "psi", "q1")


def _hello(**kw):
    base = dict(role=P.ROLE_CONTROLLER, mode=P.MODE_NONE, T=0.001, n_steps=20000,
                model_hash=bytes(range(32)), dof_names=NAMES, n_act=3)  # fmt: skip
    base.update(kw)
    return P.Hello(**base)


def _samples():
    n = len(NAMES)
    rng = np.random.default_rng(1)
    z, x = rng.normal(size=n), rng.normal(size=n)
    z[2] = np.nan
    return [
        P.encode_hello(_hello()),
        P.encode_measurement(7, 0.007, z, x, P.validity(z, x, None), (np.ones(n), x)),
        P.encode_measurement(8, 0.008, z, x, P.validity(z, x, None)),
        P.encode_command(7, 0.007, x, np.zeros(n), [1.0, 2.0, 3.0]),
        P.encode_refuse("no"),
        P.encode_bye(P.BYE_INTERRUPTED, "stopped"),
    ]


def test_round_trips():
    n = len(NAMES)
    h = P.decode(P.encode_hello(_hello(dof_names=("x", "ψ-yaw", "q1"))))
    assert h.dof_names == ("x", "ψ-yaw", "q1") and h.T == 0.001 and h.n_act == 3
    z = np.arange(n, dtype=float)
    z[1] = np.nan
    x = -np.arange(n, dtype=float)
    prev = np.concatenate([z + 1, x])
    prev[n + 2] = x[2]
    v = P.validity(z, x, prev)
    assert v[1] == 0 and v[0] == P.VALID and v[n + 2] == P.VALID | P.HELD
    m = P.decode(P.encode_measurement(2**32 - 1, 12.5, z, x, v, (np.zeros(n), x)))
    assert m.seq == 2**32 - 1 and m.t == 12.5 and np.array_equal(m.zeta, z, equal_nan=True)
    assert np.array_equal(m.valid, v) and np.array_equal(m.truth[1], x) and not m.final
    c = P.decode(P.encode_command(3, 0.003, x, 2 * x, [4.0, 5.0]))
    assert np.array_equal(c.tau, x) and np.array_equal(c.tau_cmd, 2 * x)
    assert list(c.actuators) == [4.0, 5.0]
    b = P.decode(P.encode_bye(P.BYE_FAILED, "diverged"))
    assert b.status == P.BYE_FAILED and b.text == "diverged"


def test_header_layout_is_little_endian_as_documented():
    data = P.encode_command(0x01020304, 0.25, np.array([1.5]), np.array([2.5]), [])
    assert data[:4] == b"UVMS" and data[4] == P.VERSION and data[5] == P.COMMAND
    assert data[8:12] == bytes([4, 3, 2, 1])
    assert struct.unpack("<d", data[12:20])[0] == 0.25
    assert struct.unpack("<HH", data[20:24]) == (1, 0)
    assert struct.unpack("<dd", data[24:]) == (1.5, 2.5) and len(data) == 40


@pytest.mark.parametrize("data", _samples())
def test_every_truncation_is_refused(data):
    text = isinstance(P.decode(data), P.Refuse | P.Bye)  # their text runs to the end
    for cut in range(len(data)):
        msg, why = P.try_decode(data[:cut])
        if text and cut >= P.HEADER.size:
            assert msg.text == data[P.HEADER.size : cut].decode(), cut
        else:
            assert msg is None and why, cut
    msg, why = P.try_decode(data + b"\0")
    assert msg is None or isinstance(msg, P.Refuse | P.Bye)  # text messages run to the end


def test_wrong_version_magic_counts_and_values_are_refused():
    data = bytearray(_samples()[3])
    bad = bytearray(data)
    bad[4] = P.VERSION + 1
    assert "version" in P.try_decode(bytes(bad))[1]
    bad = bytearray(data)
    bad[:4] = b"SMVU"
    assert "magic" in P.try_decode(bytes(bad))[1]
    bad = bytearray(data)
    bad[20:22] = struct.pack("<H", 65535)  # a huge DOF count
    assert P.try_decode(bytes(bad))[0] is None
    nan_cmd = P.encode_command(1, 0.0, np.array([np.nan]), np.array([0.0]), [])
    assert "non-finite" in P.try_decode(nan_cmd)[1]
    assert P.try_decode(P.encode_hello(_hello(T=-1.0)))[0] is None
    assert P.try_decode("not bytes")[0] is None


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400))
def test_random_bytes_never_raise(data):
    msg, why = P.try_decode(data)
    assert (msg is None) == bool(why)


@settings(max_examples=2000, deadline=None)
@given(
    st.sampled_from(_samples()),
    st.lists(st.tuples(st.integers(0, 399), st.integers(0, 255)), max_size=6),
    st.integers(0, 400),
    st.one_of(st.none(), st.integers(0, 65535)),
    st.one_of(st.none(), st.integers(0, 65535)),
)
def test_mutated_messages_never_raise(data, flips, cut, n, m):
    b = bytearray(data)
    for pos, val in flips:
        if pos < len(b):
            b[pos] = val
    if n is not None:
        b[20:22] = struct.pack("<H", n)
    if m is not None:
        b[22:24] = struct.pack("<H", m)
    b = bytes(b[: max(cut, 24)])
    msg, why = P.try_decode(b)
    assert (msg is None) == bool(why)
    try:
        P.decode(b)
    except P.ProtocolError:
        pass
