"""The sensors a BlueROV2-class UVMS carries, as a sensing stage for any number of DOFs.

What is measured (``docs/models/bluerov2-alpha5.md`` cites every default):

==============  =====================  ==========================================  =======
sensor          measures               error model (defaults)                      rate
==============  =====================  ==========================================  =======
pressure depth  ζ[z]                   white σ = 2 mm (Bar30 / MS5837-30BA RMS     25 Hz
                                       resolution 0.2 mbar at OSR 8192), 1 mm
                                       output step
AHRS attitude   ζ[φ, θ, ψ] (6-DOF),    Gauss–Markov, stationary σ = 0.5°, 0.5°,    200 Hz
                ζ[ψ] (4-DOF)           2.0° (VectorNav VN-100: pitch/roll 0.5°,
                                       heading 2.0° RMS), correlation time 10 s
IMU gyro        ξ[p, q, r] / ξ[r]      white, 0.0035 °/s/√Hz (VN-100) over the     200 Hz
                                       Nyquist band
DVL             ξ[u, v, w]             white σ = √(σ₀² + (a·|v|)²), a = 1.01 %     8 Hz
                                       (Water Linked A50 long-term accuracy),
                                       σ₀ = 1 mm/s floor, 0.1 mm/s resolution
joint encoders  ζ[q]                   quantised, 0.1° step                        100 Hz
==============  =====================  ==========================================  =======

Every reading is sample-and-hold: a sensor of rate f delivers a fresh value at the first
control sample at or after each of its instants n/f (so non-integer rate ratios are honoured
on average); in between, the controller sees the last value.

What is estimated, not measured:

* **x, y** by DVL dead reckoning: at each DVL update the measured body velocity, rotated by
  the measured attitude, is integrated over the time since the previous update, from the
  known initial position. The error is a random walk (it drifts, as on the real vehicle
  without USBL).
* **u, v, w between DVL pings** (``dvl_aiding = "inertial"``, default): propagated with the
  IMU's accelerometers (white noise 0.14 mg/√Hz, VN-100), pulled towards each DVL reading
  by the complementary gain ``dvl_gain``. ``"hold"``: the DVL value is held.
* **joint rates** by a filtered difference of the encoder readings, taken at the encoder's
  own rate (first-order low-pass, cutoff ``joint_velocity_cutoff_hz``, default 30 Hz).

All randomness comes from the ``np.random.Generator`` given to :meth:`RovSensing.reset`.
A non-finite true state raises :class:`~uvms.errors.PhysicsError` naming the time and DOF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numba as nb
import numpy as np
from pydantic import Field

from .._checks import positive
from ..errors import ConfigError, PhysicsError, ShapeError
from ..framework.config import NonNegFloat, PosFloat, Strict
from ..framework.forms import (
    ROV_F_ACCEL,
    ROV_F_CUTOFF,
    ROV_F_DVL_GAIN,
    ROV_F_DVL_T,
    ROV_F_NOISE,
    ROV_F_Q_T,
    ROV_F_T,
    ROV_I_CURSOR,
    ROV_I_DVL_SEEN,
    ROV_I_ENC_SEEN,
    ROV_I_INERTIAL,
    ROV_I_NV,
    ROV_I_STARTED,
    SENS_ROV,
    RovSensingArrays,
    plain_form,
)
from ..framework.specs import SensingSpec
from .base import Sensing

__all__ = [
    "RovSensing",
    "RovSensingState",
    "SensorSpec",
    "build_rov_sensing",
    "rov_sensing_schema",
    "rov_sensor_defaults",
]

_DEG = math.pi / 180.0
_MG = 9.80665e-3
#: the sensors in the order they are read (and draw their noise) at each sample
_ORDER = ("depth", "attitude", "gyro", "dvl", "encoders")
#: standard normals per noise block of the compiled loop (about 4,000 BlueROV2 samples)
NOISE_BLOCK = 1 << 16


def _pos(name, v, allow_zero=False):
    return positive(name, v, allow_zero=allow_zero)


@dataclass(frozen=True)
class SensorSpec:
    """One sensor: its error model and update rate.

    Parameters
    ----------
    rate_hz : float
        Update rate, Hz (sample-and-hold between updates; capped at the control rate).
    sigma : float or tuple of float
        Stationary standard deviation of the reading error per measured component (m, rad,
        m/s or rad/s), before quantisation.
    resolution : float
        Output step (0: none); adds Δ²/12 to the error variance.
    corr_time : float
        Correlation time of the error, s; 0 = white (independent at every update),
        > 0 = first-order Gauss–Markov with stationary ``sigma``.
    proportional : float
        Extra error proportional to the magnitude of the measured value (DVL: 0.0101).
    """

    rate_hz: float
    sigma: float | tuple[float, ...] = 0.0
    resolution: float = 0.0
    corr_time: float = 0.0
    proportional: float = 0.0

    def validated(self, name: str, n: int) -> SensorSpec:
        _pos(f"{name}.rate_hz", self.rate_hz)
        sig = np.asarray(self.sigma, dtype=float)
        if sig.ndim == 0:
            sig = np.full(n, float(sig))
        if sig.shape != (n,):
            raise ShapeError(f"{name}.sigma must be a number or {n} numbers, got {self.sigma!r}")
        if not np.all(np.isfinite(sig)) or np.any(sig < 0):
            raise PhysicsError(f"{name}.sigma must be finite and >= 0, got {self.sigma!r}")
        _pos(f"{name}.resolution", self.resolution, allow_zero=True)
        _pos(f"{name}.corr_time", self.corr_time, allow_zero=True)
        _pos(f"{name}.proportional", self.proportional, allow_zero=True)
        return self

    def error_std(self, n: int) -> np.ndarray:
        """Total RMS error per component at zero measured value, √(σ² + Δ²/12)."""
        sig = np.broadcast_to(np.asarray(self.sigma, float), (n,))
        return np.sqrt(sig**2 + self.resolution**2 / 12.0)


def rov_sensor_defaults() -> dict[str, SensorSpec]:
    """The datasheet defaults of the table in the module docstring."""
    return {
        "depth": SensorSpec(rate_hz=25.0, sigma=0.002, resolution=0.001),
        "attitude": SensorSpec(
            rate_hz=200.0, sigma=(0.5 * _DEG, 0.5 * _DEG, 2.0 * _DEG), corr_time=10.0
        ),
        "gyro": SensorSpec(rate_hz=200.0, sigma=0.0035 * _DEG * math.sqrt(100.0)),
        "dvl": SensorSpec(rate_hz=8.0, sigma=0.001, resolution=1e-4, proportional=0.0101),
        "encoders": SensorSpec(rate_hz=100.0, resolution=0.1 * _DEG),
    }


@dataclass
class _Channel:
    spec: SensorSpec
    idx: np.ndarray  # indices in ζ or ξ
    period: float  # 1/rate, s
    a: np.ndarray  # Gauss–Markov pole per component (0 = white)
    sigma: np.ndarray
    last_n: int = -1
    err: np.ndarray = field(default_factory=lambda: np.zeros(0))
    held: np.ndarray = field(default_factory=lambda: np.zeros(0))
    updates: int = 0


@dataclass
class RovSensingState:
    """Per-run state of :class:`RovSensing` (from ``reset``)."""

    rng: np.random.Generator
    channels: dict[str, _Channel]
    zeta: np.ndarray
    xi: np.ndarray
    pos_xy: np.ndarray  # dead-reckoned x, y
    dvl_t: float
    xi_prev_true: np.ndarray
    v_est: np.ndarray  # DVL-aided body velocity estimate
    q_prev: np.ndarray
    q_prev_t: float
    qd_est: np.ndarray
    started: bool = False
    _dvl_seen: int = 0
    _enc_seen: int = 0


class RovSensing(Sensing):
    """Depth, AHRS, gyro, DVL and joint encoders of an ROV-borne arm (any number of joints).

    Parameters
    ----------
    T : float
        Control sample time, s.
    n_dof : int
        Length of ζ and ξ: vehicle DOFs + joints.
    vehicle_dofs : {"6dof", "4dof"}
        6-DOF: ζ = [x, y, z, φ, θ, ψ, q…], ξ = [u, v, w, p, q, r, q̇…];
        4-DOF: ζ = [x, y, z, ψ, q…], ξ = [u, v, w, r, q̇…].
    sensors : dict, optional
        Replaces entries of :func:`rov_sensor_defaults` (keys depth, attitude, gyro, dvl,
        encoders).
    noise_scale : float, default 1
        Multiplies every noise σ (not the quantisation, not the rates).
    dvl_aiding : {"inertial", "hold"}
    dvl_gain : float in (0, 1], default 0.3
        Complementary-filter gain applied at each DVL update (``"inertial"``).
    accel_noise : float, default 0.14 mg/√Hz in m/s²/√Hz
        Accelerometer noise density for the inertial propagation.
    joint_velocity_cutoff_hz : float, default 30
        Low-pass cutoff of the joint-rate estimate, Hz. 10 Hz made the DTDE joint loops of
        the bluerov2-alpha5 scenario limit-cycle (the lag, not the noise: see
        docs/models/bluerov2-alpha5.md); at 30 Hz and 100 Hz encoders it is nearly a plain
        difference (the DTDE sum of differences telescopes, so quantisation does not build up).
    """

    def __init__(
        self,
        T: float,
        n_dof: int,
        vehicle_dofs: str = "6dof",
        *,
        sensors: dict[str, SensorSpec] | None = None,
        noise_scale: float = 1.0,
        dvl_aiding: str = "inertial",
        dvl_gain: float = 0.3,
        accel_noise: float = 0.14 * _MG,
        joint_velocity_cutoff_hz: float = 30.0,
    ):
        self.T = _pos("T (s)", T)
        if vehicle_dofs not in ("6dof", "4dof"):
            raise ConfigError(f"vehicle_dofs must be '6dof' or '4dof', got {vehicle_dofs!r}")
        nv = 6 if vehicle_dofs == "6dof" else 4
        if not (isinstance(n_dof, int) and n_dof >= nv):
            raise ConfigError(
                f"n_dof must be an int >= {nv} for a {vehicle_dofs} vehicle, got {n_dof!r}"
            )
        if dvl_aiding not in ("inertial", "hold"):
            raise ConfigError(f"dvl_aiding must be 'inertial' or 'hold', got {dvl_aiding!r}")
        if not (isinstance(dvl_gain, int | float) and 0.0 < dvl_gain <= 1.0):
            raise PhysicsError(f"dvl_gain must be in (0, 1], got {dvl_gain!r}")
        specs = rov_sensor_defaults()
        unknown = sorted(set(sensors or {}) - set(specs))
        if unknown:
            raise ConfigError(f"unknown sensor(s) {unknown}; valid: {sorted(specs)}")
        specs.update(sensors or {})
        self.n, self.nv, self.vehicle_dofs = n_dof, nv, vehicle_dofs
        self.noise_scale = _pos("noise_scale", noise_scale, allow_zero=True)
        self.dvl_aiding, self.dvl_gain = dvl_aiding, float(dvl_gain)
        self.accel_noise = _pos("accel_noise", accel_noise, allow_zero=True)
        self.joint_cutoff = _pos("joint_velocity_cutoff_hz", joint_velocity_cutoff_hz)
        att = (3, 4, 5) if nv == 6 else (3,)
        rates = (3, 4, 5) if nv == 6 else (3,)
        self._layout = {  # sensor -> (ζ or ξ, indices)
            "depth": ("zeta", (2,)),
            "attitude": ("zeta", att),
            "gyro": ("xi", rates),
            "dvl": ("xi", (0, 1, 2)),
            "encoders": ("zeta", tuple(range(nv, n_dof))),
        }
        if nv == 4:  # one heading: keep the heading σ of a 3-angle AHRS spec
            s = specs["attitude"]
            if np.ndim(s.sigma) == 1 and len(s.sigma) == 3:
                specs["attitude"] = SensorSpec(s.rate_hz, s.sigma[2], s.resolution, s.corr_time)
        self.specs = {k: specs[k].validated(k, len(self._layout[k][1]) or 1) for k in specs}
        self.joint_idx = np.arange(nv, n_dof)

    # --- per-run state -----------------------------------------------------------------

    def reset(self, rng: np.random.Generator, n_steps: int) -> RovSensingState:
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator, got {rng!r}")
        chans = {}
        for name, spec in self.specs.items():
            idx = np.array(self._layout[name][1], dtype=int)
            m = idx.size
            sig = self.noise_scale * np.broadcast_to(np.asarray(spec.sigma, float), (m,)).copy()
            period = 1.0 / spec.rate_hz
            a = np.full(m, math.exp(-period / spec.corr_time) if spec.corr_time > 0 else 0.0)
            chans[name] = _Channel(spec, idx, period, a, sig, err=np.zeros(m), held=np.zeros(m))
        nj = self.n - self.nv
        return RovSensingState(
            rng=rng,
            channels=chans,
            zeta=np.full(self.n, np.nan),
            xi=np.full(self.n, np.nan),
            pos_xy=np.zeros(2),
            dvl_t=0.0,
            xi_prev_true=np.zeros(self.n),
            v_est=np.zeros(3),
            q_prev=np.zeros(nj),
            q_prev_t=0.0,
            qd_est=np.zeros(nj),
        )

    def n_updates(self, state: RovSensingState) -> dict[str, int]:
        """Fresh readings delivered so far, per sensor."""
        return {k: c.updates for k, c in state.channels.items()}

    # --- the compiled loop's form ------------------------------------------------------

    def compiled_form(self):
        """The form for :mod:`uvms.sim.compiled` (:data:`SENS_ROV`), or None for a
        subclass that overrides ``measure`` (it runs in the Python loop)."""
        if type(self).measure is not RovSensing.measure or list(self._layout) != list(_ORDER):
            return None
        return plain_form(SENS_ROV)

    def compiled_arrays(self, state: RovSensingState) -> RovSensingArrays:
        """Copies of ``state`` that :func:`rov_measure` works on (written back by
        :meth:`compiled_done`); the first noise block is drawn here."""
        ch = [state.channels[k] for k in _ORDER]
        sizes = [c.idx.size for c in ch]
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

        def cat(get):
            return np.concatenate([np.asarray(get(c), float) for c in ch])

        nv = self.nv
        ri = np.array([int(state.started), state._dvl_seen, state._enc_seen, 0,
                       int(self.dvl_aiding == "inertial"), nv], dtype=np.int64)  # fmt: skip
        rf = np.array([self.T, self.noise_scale, self.dvl_gain, self.accel_noise,
                       self.joint_cutoff, state.dvl_t, state.q_prev_t])  # fmt: skip
        zeta_kind = np.array([int(self._layout[k][0] == "xi") for k in _ORDER], dtype=np.int64)
        return RovSensingArrays(
            ri=ri, rf=rf, c_kind=zeta_kind, c_start=start,
            c_idx=np.concatenate([c.idx for c in ch]).astype(np.int64),
            c_sigma=cat(lambda c: c.sigma), c_a=cat(lambda c: c.a), c_err=cat(lambda c: c.err),
            c_held=cat(lambda c: c.held), c_period=np.array([c.period for c in ch]),
            c_res=np.array([c.spec.resolution for c in ch], float),
            c_corr=np.array([c.spec.corr_time for c in ch], float),
            c_prop=np.array([self.noise_scale * c.spec.proportional for c in ch], float),
            c_last=np.array([c.last_n for c in ch], dtype=np.int64),
            c_updates=np.array([c.updates for c in ch], dtype=np.int64),
            noise=state.rng.standard_normal(NOISE_BLOCK),
            pos_xy=np.array(state.pos_xy, float), xi_prev=np.array(state.xi_prev_true, float),
            v_est=np.array(state.v_est, float), q_prev=np.array(state.q_prev, float),
            qd_est=np.array(state.qd_est, float), joint_idx=self.joint_idx.astype(np.int64),
            zm=np.array(state.zeta, float), xm=np.array(state.xi, float),
        )  # fmt: skip

    def compiled_refill(self, state: RovSensingState, arrays: RovSensingArrays, k: int):
        """The unread noise followed by the next block from the stage's generator: the
        normals are read in the order the Python loop draws them."""
        cur = int(arrays.ri[ROV_I_CURSOR])
        noise = np.concatenate([arrays.noise[cur:], state.rng.standard_normal(NOISE_BLOCK)])
        arrays.ri[ROV_I_CURSOR] = 0
        return arrays._replace(noise=noise)

    def compiled_done(self, state: RovSensingState, a: RovSensingArrays) -> None:
        """Write the compiled loop's sensor state back into ``state`` (as ``measure`` left it).

        The generator has drawn ahead by the unread part of the last block."""
        for i, name in enumerate(_ORDER):
            c = state.channels[name]
            sl = slice(int(a.c_start[i]), int(a.c_start[i + 1]))
            c.err, c.held = a.c_err[sl].copy(), a.c_held[sl].copy()
            c.last_n, c.updates = int(a.c_last[i]), int(a.c_updates[i])
        state.started = bool(a.ri[ROV_I_STARTED])
        state._dvl_seen, state._enc_seen = int(a.ri[ROV_I_DVL_SEEN]), int(a.ri[ROV_I_ENC_SEEN])
        state.dvl_t, state.q_prev_t = float(a.rf[ROV_F_DVL_T]), float(a.rf[ROV_F_Q_T])
        state.pos_xy, state.xi_prev_true = a.pos_xy.copy(), a.xi_prev.copy()
        state.v_est, state.q_prev, state.qd_est = a.v_est.copy(), a.q_prev.copy(), a.qd_est.copy()
        state.zeta[:], state.xi[:] = a.zm, a.xm

    # --- one sample --------------------------------------------------------------------

    def _read(self, st: RovSensingState, name: str, k: int, true: np.ndarray) -> bool:
        """Update channel ``name`` if a fresh reading is due at sample k; True if it was."""
        c = st.channels[name]
        if c.idx.size == 0:
            return False
        n_k = math.floor(k * self.T / c.period + 1e-9)
        if n_k == c.last_n:
            return False
        c.last_n = n_k
        c.updates += 1
        x = true[c.idx]
        w = st.rng.standard_normal(c.idx.size)
        sig = c.sigma
        if c.spec.proportional > 0:
            sig = np.sqrt(sig**2 + (self.noise_scale * c.spec.proportional * x) ** 2)
        if c.spec.corr_time > 0:
            if c.updates == 1:
                c.err = sig * w
            else:
                c.err = c.a * c.err + np.sqrt(1.0 - c.a**2) * sig * w
            y = x + c.err
        else:
            y = x + sig * w
        if c.spec.resolution > 0:
            y = np.round(y / c.spec.resolution) * c.spec.resolution
        c.held = y
        return True

    def measure(self, state, k, zeta, xi):
        st = state
        zeta = np.asarray(zeta, float)
        xi = np.asarray(xi, float)
        if zeta.shape != (self.n,) or xi.shape != (self.n,):
            raise ShapeError(
                f"zeta and xi must have shape ({self.n},), got {zeta.shape} and {xi.shape}"
            )
        if not (np.all(np.isfinite(zeta)) and np.all(np.isfinite(xi))):
            bad = int(np.flatnonzero(~(np.isfinite(zeta) & np.isfinite(xi)))[0])
            which = "zeta" if not np.isfinite(zeta[bad]) else "xi"
            raise PhysicsError(
                f"sensing: non-finite true state {which}[{bad}] at t = {k * self.T:.6g} s "
                f"(sample {k}); the plant diverged before the sensors"
            )
        t = k * self.T
        ch = st.channels
        zm, xm = st.zeta, st.xi
        for name, (kind, _) in self._layout.items():
            if self._read(st, name, k, zeta if kind == "zeta" else xi):
                c = ch[name]
                (zm if kind == "zeta" else xm)[c.idx] = c.held

        # body velocity: DVL, optionally aided by the accelerometers between pings
        dvl = ch["dvl"]
        if not st.started:
            st.v_est = dvl.held.copy()
            st.pos_xy = zeta[:2].copy()
            st.dvl_t = t
            st.xi_prev_true = xi.copy()
            st.q_prev = zm[self.joint_idx].copy()
            st.q_prev_t = t
            st._dvl_seen = dvl.updates
            st._enc_seen = ch["encoders"].updates
            st.started = True
        else:
            if self.dvl_aiding == "inertial":
                acc = (xi[:3] - st.xi_prev_true[:3]) / self.T
                s_acc = self.noise_scale * self.accel_noise * math.sqrt(0.5 / self.T)
                acc = acc + s_acc * st.rng.standard_normal(3)
                st.v_est = st.v_est + acc * self.T
            st.xi_prev_true = xi.copy()
            if dvl.updates != st._dvl_seen:  # a fresh ping this sample
                st._dvl_seen = dvl.updates
                if self.dvl_aiding == "inertial":
                    st.v_est = st.v_est + self.dvl_gain * (dvl.held - st.v_est)
                else:
                    st.v_est = dvl.held.copy()
                # dead reckoning over the time since the previous ping, measured attitude
                dt = t - st.dvl_t
                st.pos_xy = st.pos_xy + dt * (self._rotation(zm) @ dvl.held)[:2]
                st.dvl_t = t
        xm[:3] = st.v_est
        zm[:2] = st.pos_xy

        # joint rates: filtered difference at the encoder rate, held in between
        enc = ch["encoders"]
        if enc.idx.size and enc.updates != st._enc_seen:
            st._enc_seen = enc.updates
            dt = t - st.q_prev_t
            if dt > 0:
                a = math.exp(-2.0 * math.pi * self.joint_cutoff * dt)
                d = (zm[self.joint_idx] - st.q_prev) / dt
                st.qd_est = a * st.qd_est + (1.0 - a) * d
            st.q_prev = zm[self.joint_idx].copy()
            st.q_prev_t = t
        xm[self.joint_idx] = st.qd_est
        return zm.copy(), xm.copy()

    def _rotation(self, zm: np.ndarray) -> np.ndarray:
        """Body-to-NED rotation from the measured attitude (ZYX Euler, Fossen)."""
        if self.nv == 6:
            phi, th, psi = zm[3], zm[4], zm[5]
        else:
            phi, th, psi = 0.0, 0.0, zm[3]
        cf, sf, ct, s_t, cp, sp = (
            math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi),
        )  # fmt: skip
        return np.array(
            [
                [cp * ct, -sp * cf + cp * s_t * sf, sp * sf + cp * cf * s_t],
                [sp * ct, cp * cf + sf * s_t * sp, -cp * sf + s_t * sp * cf],
                [-s_t, ct * sf, ct * cf],
            ]
        )


# --- the compiled twin of RovSensing.measure ----------------------------------------------


@nb.njit(cache=True)
def rov_measure(k, zeta, xi, a):
    """:meth:`RovSensing.measure` at sample k for the compiled loop, in place in ``a``
    (:class:`~uvms.framework.forms.RovSensingArrays`): ``a.zm``, ``a.xm`` are the
    measured ζ, ξ. The same operations in the same order, reading the standard normals
    from ``a.noise`` in the order the Python stage draws them from its generator.

    Returns False, doing nothing, if the block lacks the normals sample k needs (the
    caller draws more and calls again).
    """
    ri, rf = a.ri, a.rf
    T = rf[ROV_F_T]
    ns = len(a.c_period)
    # the normals this sample reads: one per component of each sensor due, 3 accelerometers
    need = 0
    for c in range(ns):
        m = a.c_start[c + 1] - a.c_start[c]
        if m > 0 and math.floor(k * T / a.c_period[c] + 1e-9) != a.c_last[c]:
            need += m
    inertial = ri[ROV_I_INERTIAL] != 0
    if ri[ROV_I_STARTED] != 0 and inertial:
        need += 3
    cur = ri[ROV_I_CURSOR]
    if cur + need > a.noise.shape[0]:
        return False
    zm, xm, noise = a.zm, a.xm, a.noise
    for c in range(ns):
        s0, s1 = a.c_start[c], a.c_start[c + 1]
        if s1 == s0:
            continue
        n_k = math.floor(k * T / a.c_period[c] + 1e-9)
        if n_k == a.c_last[c]:
            continue
        a.c_last[c] = n_k
        a.c_updates[c] += 1
        true = xi if a.c_kind[c] == 1 else zeta
        res = a.c_res[c]
        for i in range(s0, s1):
            x = true[a.c_idx[i]]
            w = noise[cur]
            cur += 1
            sig = a.c_sigma[i]
            if a.c_prop[c] > 0:
                sig = math.sqrt(sig**2 + (a.c_prop[c] * x) ** 2)
            if a.c_corr[c] > 0:
                if a.c_updates[c] == 1:
                    a.c_err[i] = sig * w
                else:
                    ai = a.c_a[i]
                    a.c_err[i] = ai * a.c_err[i] + math.sqrt(1.0 - ai**2) * sig * w
                y = x + a.c_err[i]
            else:
                y = x + sig * w
            if res > 0:
                y = np.rint(y / res) * res
            a.c_held[i] = y
            if a.c_kind[c] == 1:
                xm[a.c_idx[i]] = y
            else:
                zm[a.c_idx[i]] = y
    t = k * T
    d0 = a.c_start[3]  # the DVL's held reading: c_held[d0 : d0 + 3]
    v = a.v_est
    if ri[ROV_I_STARTED] == 0:
        for i in range(3):
            v[i] = a.c_held[d0 + i]
        a.pos_xy[0] = zeta[0]
        a.pos_xy[1] = zeta[1]
        rf[ROV_F_DVL_T] = t
        a.xi_prev[:] = xi
        for i in range(a.joint_idx.shape[0]):
            a.q_prev[i] = zm[a.joint_idx[i]]
        rf[ROV_F_Q_T] = t
        ri[ROV_I_DVL_SEEN] = a.c_updates[3]
        ri[ROV_I_ENC_SEEN] = a.c_updates[4]
        ri[ROV_I_STARTED] = 1
    else:
        if inertial:
            s_acc = rf[ROV_F_NOISE] * rf[ROV_F_ACCEL] * math.sqrt(0.5 / T)
            for i in range(3):
                acc = (xi[i] - a.xi_prev[i]) / T
                acc = acc + s_acc * noise[cur]
                cur += 1
                v[i] = v[i] + acc * T
        a.xi_prev[:] = xi
        if a.c_updates[3] != ri[ROV_I_DVL_SEEN]:  # a fresh ping this sample
            ri[ROV_I_DVL_SEEN] = a.c_updates[3]
            g = rf[ROV_F_DVL_GAIN]
            for i in range(3):
                h = a.c_held[d0 + i]
                v[i] = v[i] + g * (h - v[i]) if inertial else h
            # dead reckoning over the time since the previous ping, measured attitude
            dt = t - rf[ROV_F_DVL_T]
            if ri[ROV_I_NV] == 6:
                phi, th, psi = zm[3], zm[4], zm[5]
            else:
                phi, th, psi = 0.0, 0.0, zm[3]
            cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
            cp, sp = math.cos(psi), math.sin(psi)
            h0, h1, h2 = a.c_held[d0], a.c_held[d0 + 1], a.c_held[d0 + 2]
            nx = cp * ct * h0 + (-sp * cf + cp * st * sf) * h1 + (sp * sf + cp * cf * st) * h2
            ny = sp * ct * h0 + (cp * cf + sf * st * sp) * h1 + (-cp * sf + st * sp * cf) * h2
            a.pos_xy[0] = a.pos_xy[0] + dt * nx
            a.pos_xy[1] = a.pos_xy[1] + dt * ny
            rf[ROV_F_DVL_T] = t
    ri[ROV_I_CURSOR] = cur
    for i in range(3):
        xm[i] = v[i]
    zm[0] = a.pos_xy[0]
    zm[1] = a.pos_xy[1]
    # joint rates: filtered difference at the encoder rate, held in between
    nj = a.joint_idx.shape[0]
    if nj > 0 and a.c_updates[4] != ri[ROV_I_ENC_SEEN]:
        ri[ROV_I_ENC_SEEN] = a.c_updates[4]
        dt = t - rf[ROV_F_Q_T]
        if dt > 0:
            al = math.exp(-2.0 * math.pi * rf[ROV_F_CUTOFF] * dt)
            for i in range(nj):
                d = (zm[a.joint_idx[i]] - a.q_prev[i]) / dt
                a.qd_est[i] = al * a.qd_est[i] + (1.0 - al) * d
        for i in range(nj):
            a.q_prev[i] = zm[a.joint_idx[i]]
        rf[ROV_F_Q_T] = t
    for i in range(nj):
        xm[a.joint_idx[i]] = a.qd_est[i]
    return True


# --- scenario table ----------------------------------------------------------------------

_SENSOR_KEYS = ("depth", "attitude", "gyro", "dvl", "encoders")


class SensorTable(Strict):
    """One sensor of a ``kind = "rov"`` table: the fields of :class:`SensorSpec`."""

    rate_hz: PosFloat
    sigma: NonNegFloat | list[NonNegFloat] = 0.0
    resolution: NonNegFloat = 0.0
    corr_time: NonNegFloat = 0.0
    proportional: NonNegFloat = 0.0


class RovSensingConfig(Strict):
    """``[sensing] kind = "rov"`` (see :func:`rov_sensing_schema`)."""

    kind: Literal["rov"] = "rov"
    noise_scale: NonNegFloat = 1.0
    dvl_aiding: Literal["inertial", "hold"] = "inertial"
    dvl_gain: Annotated[float, Field(strict=True, gt=0, le=1, allow_inf_nan=False)] = 0.3
    accel_noise: NonNegFloat = 0.14 * _MG
    joint_velocity_cutoff_hz: PosFloat = 30.0
    depth: SensorTable | None = None
    attitude: SensorTable | None = None
    gyro: SensorTable | None = None
    dvl: SensorTable | None = None
    encoders: SensorTable | None = None

    @property
    def dropout_rate(self) -> float:
        """0: these sensors have no dropout model (``kind = "pool"`` has one)."""
        return 0.0


def rov_sensing_schema():
    """The pydantic schema of a ``[sensing] kind = "rov"`` table (frozen, ``extra="forbid"``).

    Keys: ``noise_scale``, ``dvl_aiding``, ``dvl_gain``, ``accel_noise`` (m/s²/√Hz),
    ``joint_velocity_cutoff_hz``, and one optional inline table per sensor (``depth``,
    ``attitude``, ``gyro``, ``dvl``, ``encoders``) with the fields of :class:`SensorSpec`
    (``rate_hz``, ``sigma``, ``resolution``, ``corr_time``, ``proportional``; SI units).
    A sensor table replaces that sensor's defaults as a whole.
    """
    return RovSensingConfig


def build_rov_sensing(cfg, T: float, n_dof: int, vehicle_dofs: str) -> RovSensing:
    """A :class:`RovSensing` from a validated ``[sensing] kind = "rov"`` table.

    Parameters
    ----------
    cfg : the model of :func:`rov_sensing_schema` (or a dict of it).
    T : control period, s.  n_dof, vehicle_dofs : from the plant (``plant.dof``,
        ``plant.vehicle_dofs``).
    """
    schema = rov_sensing_schema()
    if not isinstance(cfg, schema):
        cfg = schema.model_validate(cfg)
    sensors = {}
    for key in _SENSOR_KEYS:
        tab = getattr(cfg, key)
        if tab is not None:
            d = tab.model_dump()
            if isinstance(d["sigma"], list):
                d["sigma"] = tuple(d["sigma"])
            sensors[key] = SensorSpec(**d)
    return RovSensing(
        T, n_dof, vehicle_dofs, sensors=sensors, noise_scale=cfg.noise_scale,
        dvl_aiding=cfg.dvl_aiding, dvl_gain=cfg.dvl_gain, accel_noise=cfg.accel_noise,
        joint_velocity_cutoff_hz=cfg.joint_velocity_cutoff_hz,
    )  # fmt: skip


def build(cfg, T: float, plant=None) -> RovSensing:
    """The stage of a ``[sensing] kind = "rov"`` table for ``plant`` (default: the paper's)."""
    n, vdofs = (9, "4dof") if plant is None else (plant.dof, plant.vehicle_dofs)
    try:
        return build_rov_sensing(cfg, T, n, vdofs)
    except ConfigError as exc:
        raise ConfigError(f"sensing: {exc}") from None


SPEC = SensingSpec(
    kind="rov",
    config=RovSensingConfig,
    build=build,
    summary="depth, AHRS, gyro, DVL and joint encoders of an ROV, for any plant",
    compiled_code=SENS_ROV,
)
