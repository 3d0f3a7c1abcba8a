"""A run as a ROS 2 bag (MCAP storage) with standard messages, written with ``rosbags``.

Topics (one message per logged row, stamped ``t0 + t_k``; ``t0`` the run's
start time from its manifest, or 0):

* ``/uvms/odometry`` (``nav_msgs/msg/Odometry``): vehicle pose (x, y, z; ZYX φ, θ, ψ as
  a quaternion) in ``world_ned``, twist u, v, w, p, q, r in ``base_link``;
* ``/uvms/odometry/desired`` (Odometry): ζ_d's vehicle part (twist zero);
* ``/uvms/joint_states`` (``sensor_msgs/msg/JointState``): q, q̇ and τ applied;
* ``/uvms/joint_states/desired`` (JointState): q_d, q̇_d and the commanded τ(k);
* ``/uvms/wrench/commanded``, ``/uvms/wrench/applied``
  (``geometry_msgs/msg/WrenchStamped``): the vehicle part of τ(k) and of τ received;
* ``/uvms/end_effector``, ``/uvms/end_effector/desired``
  (``geometry_msgs/msg/PointStamped``): the end effector of ζ and of ζ_d, ``world_ned``;
* ``/uvms/thrust`` (``std_msgs/msg/Float64MultiArray``): thruster forces, N (if any).

Values keep the project's conventions (NED inertial frame, forward-starboard-down
body frame, SI units); nothing is converted to ROS's ENU/FLU. A 4-DOF vehicle
(x, y, z, ψ) has φ = θ = 0 and K = M = 0. Drive commands in volts (pool runs)
go into ``/uvms/joint_states/desired`` effort as they are (V).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

VEHICLE = ("x", "y", "z", "phi", "theta", "psi")
TOPICS = {
    "/uvms/odometry": "nav_msgs/msg/Odometry",
    "/uvms/odometry/desired": "nav_msgs/msg/Odometry",
    "/uvms/joint_states": "sensor_msgs/msg/JointState",
    "/uvms/joint_states/desired": "sensor_msgs/msg/JointState",
    "/uvms/wrench/commanded": "geometry_msgs/msg/WrenchStamped",
    "/uvms/wrench/applied": "geometry_msgs/msg/WrenchStamped",
    "/uvms/end_effector": "geometry_msgs/msg/PointStamped",
    "/uvms/end_effector/desired": "geometry_msgs/msg/PointStamped",
    "/uvms/thrust": "std_msgs/msg/Float64MultiArray",
}
WORLD, BODY = "world_ned", "base_link"


def quaternion_zyx(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = R_z(ψ) R_y(θ) R_x(φ) (Fossen's ZYX Euler angles, Eq. 2.18)."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
        cf * ct * cp + sf * st * sp,
    )


def run_signals(run_dir: Path) -> dict:
    """The arrays a bag is made of, from a run directory's trajectory (Parquet or npz)."""
    from .runs.trajectory import _force_unit, _unit, read_run, xi_names

    cols, meta = read_run(Path(run_dir))
    by = {name: values for name, values, *_ in cols}
    names = list(meta["dof_order"])
    units = list(meta["dof_units"])
    cmd_units = meta.get("command_units") or [_force_unit(u) for u in units]
    xin = xi_names(names)

    def stack(fmt):
        return np.column_stack(
            [by[fmt(i, d, u)] for i, (d, u) in enumerate(zip(names, units, strict=True))]
        )

    out = {
        "t": by["t_s"],
        "names": names,
        "vehicle": [d for d in names if d in VEHICLE],
        "zeta": stack(lambda i, d, u: f"{d}_{_unit(u)}"),
        "zeta_d": stack(lambda i, d, u: f"{d}_d_{_unit(u)}"),
        "zeta_d_dot": stack(lambda i, d, u: f"{d}_d_dot_{_unit(u + '/s')}"),
        "xi": stack(lambda i, d, u: f"{xin[i]}_{_unit(u + '/s')}"),
        "tau": stack(lambda i, d, u: f"tau_{d}_{_unit(_force_unit(u))}"),
        "tau_cmd": stack(lambda i, d, u: f"tau_cmd_{d}_{_unit(cmd_units[i])}"),
        "ee": np.column_stack([by[f"ee_{a}_m"] for a in "xyz"]) if "ee_x_m" in by else None,
        "ee_d": np.column_stack([by[f"ee_d_{a}_m"] for a in "xyz"]) if "ee_d_x_m" in by else None,
    }
    thr = sorted((k for k in by if k.startswith("thrust_T")), key=lambda k: int(k[8:-2]))
    out["thrust"] = np.column_stack([by[k] for k in thr]) if thr else None
    out["thrust_names"] = [k[7:-2] for k in thr]
    return out


def _vehicle_parts(sig, row, arr):
    """(x, y, z, φ, θ, ψ) of a ζ-like row and (X, Y, Z, K, M, N) of a τ-like row."""
    names = sig["names"]
    v = dict.fromkeys(VEHICLE, 0.0)
    for i, d in enumerate(names):
        if d in VEHICLE:
            v[d] = float(arr[row, i])
    return [v[d] for d in VEHICLE]


def start_ns(run_dir: Path) -> int:
    """The run's start time (manifest ``started``) in ns since the epoch, or 0."""
    import datetime as dt
    import json

    try:
        started = json.loads((Path(run_dir) / "manifest.json").read_text())["started"]
        return int(dt.datetime.fromisoformat(started).timestamp()) * 1_000_000_000
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def write_bag(run_dir: Path, target: Path) -> dict:
    """Write ``target`` (a new ROS 2 bag directory: metadata.yaml + one .mcap file).

    Written under a temporary name beside ``target`` and renamed when complete.
    Returns ``{"messages": count, "topics": {topic: count}, "files": [...]}``.
    """
    import shutil

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    target = Path(target)
    if target.exists():
        raise FileExistsError(target)
    sig = run_signals(run_dir)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point, Quat, Vec = (
        T["geometry_msgs/msg/Point"],
        T["geometry_msgs/msg/Quaternion"],
        T["geometry_msgs/msg/Vector3"],
    )
    Pose, Twist = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Twist"]
    PoseC, TwistC = (
        T["geometry_msgs/msg/PoseWithCovariance"],
        T["geometry_msgs/msg/TwistWithCovariance"],
    )
    Odom, Joint = T["nav_msgs/msg/Odometry"], T["sensor_msgs/msg/JointState"]
    Wrench, WrenchS = T["geometry_msgs/msg/Wrench"], T["geometry_msgs/msg/WrenchStamped"]
    PointS = T["geometry_msgs/msg/PointStamped"]
    F64, Layout, Dim = (
        T["std_msgs/msg/Float64MultiArray"],
        T["std_msgs/msg/MultiArrayLayout"],
        T["std_msgs/msg/MultiArrayDimension"],
    )
    names = sig["names"]
    nv = len(sig["vehicle"])
    joints = names[nv:]
    zeros36 = np.zeros(36)
    t0 = start_ns(run_dir)
    # the bag's file is named after its directory: build it as tmp_parent/NAME, then move
    tmp_parent = target.with_name(f".{target.name}.partial")
    if tmp_parent.exists():
        shutil.rmtree(tmp_parent)
    tmp_parent.mkdir()
    tmp = tmp_parent / target.name
    counts = dict.fromkeys(TOPICS, 0)
    try:
        with Writer(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {}
            for topic, mtype in TOPICS.items():
                if topic == "/uvms/thrust" and sig["thrust"] is None:
                    continue
                if topic.startswith("/uvms/end_effector") and sig["ee"] is None:
                    continue
                conns[topic] = w.add_connection(topic, mtype, typestore=ts)

            def put(topic, msg, ns):
                w.write(conns[topic], ns, ts.serialize_cdr(msg, TOPICS[topic]))
                counts[topic] += 1

            for k, t in enumerate(sig["t"]):
                ns = t0 + int(round(float(t) * 1e9))
                stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                hw, hb = Header(stamp=stamp, frame_id=WORLD), Header(stamp=stamp, frame_id=BODY)
                for topic, z, vel in (("/uvms/odometry", sig["zeta"], sig["xi"]),
                                      ("/uvms/odometry/desired", sig["zeta_d"], None)):  # fmt: skip
                    x, y, zz, ph, th, ps = _vehicle_parts(sig, k, z)
                    q = quaternion_zyx(ph, th, ps)
                    lin = ang = (0.0, 0.0, 0.0)
                    if vel is not None:
                        u = _vehicle_parts(sig, k, vel)
                        lin, ang = u[:3], u[3:]
                    put(topic, Odom(
                        header=hw, child_frame_id=BODY,
                        pose=PoseC(pose=Pose(position=Point(x=x, y=y, z=zz),
                                             orientation=Quat(x=q[0], y=q[1], z=q[2], w=q[3])),
                                   covariance=zeros36),
                        twist=TwistC(twist=Twist(linear=Vec(x=lin[0], y=lin[1], z=lin[2]),
                                                 angular=Vec(x=ang[0], y=ang[1], z=ang[2])),
                                     covariance=zeros36),
                    ), ns)  # fmt: skip
                put("/uvms/joint_states", Joint(
                    header=hb, name=list(joints), position=sig["zeta"][k, nv:].copy(),
                    velocity=sig["xi"][k, nv:].copy(), effort=sig["tau"][k, nv:].copy(),
                ), ns)  # fmt: skip
                put("/uvms/joint_states/desired", Joint(
                    header=hb, name=list(joints), position=sig["zeta_d"][k, nv:].copy(),
                    velocity=sig["zeta_d_dot"][k, nv:].copy(),
                    effort=sig["tau_cmd"][k, nv:].copy(),
                ), ns)  # fmt: skip
                for topic, arr in (("/uvms/wrench/commanded", sig["tau_cmd"]),
                                   ("/uvms/wrench/applied", sig["tau"])):  # fmt: skip
                    f = _vehicle_parts(sig, k, arr)
                    put(topic, WrenchS(header=hb, wrench=Wrench(
                        force=Vec(x=f[0], y=f[1], z=f[2]), torque=Vec(x=f[3], y=f[4], z=f[5]),
                    )), ns)  # fmt: skip
                if sig["ee"] is not None:
                    for topic, arr in (("/uvms/end_effector", sig["ee"]),
                                       ("/uvms/end_effector/desired", sig["ee_d"])):  # fmt: skip
                        e = arr[k]
                        put(topic, PointS(header=hw, point=Point(
                            x=float(e[0]), y=float(e[1]), z=float(e[2]))), ns)  # fmt: skip
                if sig["thrust"] is not None:
                    m = sig["thrust"].shape[1]
                    put("/uvms/thrust", F64(
                        layout=Layout(dim=[Dim(label="thrusters " + ",".join(sig["thrust_names"]),
                                               size=m, stride=m)], data_offset=0),
                        data=sig["thrust"][k].copy(),
                    ), ns)  # fmt: skip
        tmp.rename(target)
    finally:
        shutil.rmtree(tmp_parent, ignore_errors=True)
    files = sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file())
    counts = {k: v for k, v in counts.items() if v}
    return {"messages": sum(counts.values()), "topics": counts, "files": files}


def cmd_export_mcap(args) -> int:
    """``uvms export RUN_DIR --to mcap [--out DIR]``: the bag into RUN_DIR/rosbag2 (or DIR)."""
    import sys

    from .errors import ConfigError
    from .runs.rundir import RunDir, RunDirError, verify

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"RUN_DIR {args.run_dir!r} is not a directory (a `uvms run` --out)")
    target = Path(args.out) if args.out else run_dir / "rosbag2"
    if target.exists():
        raise ConfigError(
            f"--out {str(target)!r} exists; a ROS 2 bag is a new directory: remove it or give "
            "another --out"
        )
    if not target.parent.is_dir():
        raise ConfigError(f"--out {str(target)!r}: {str(target.parent)!r} does not exist")
    inside = target.resolve().parent == run_dir.resolve()
    rd = RunDir(run_dir, flag="RUN_DIR")
    if inside:
        rd.lock_existing()
    try:
        verify(run_dir, check=not args.no_verify,
               warn=lambda text: print(f"warning: {text}", file=sys.stderr))  # fmt: skip
        status = rd.manifest().get("status")
        if status not in (None, "complete"):
            print(f"warning: the run's manifest says {status!r}: the trajectory may be "
                  "incomplete", file=sys.stderr)  # fmt: skip
        try:
            info = write_bag(run_dir, target)
        except ImportError as exc:
            raise ConfigError(f"--to mcap needs the rosbags package ({exc}): pip install "
                              "rosbags") from None  # fmt: skip
        except OSError as exc:
            raise RunDirError(f"cannot write {str(target)!r} ({exc.strerror or exc})") from None
        if inside:
            for f in info["files"]:
                rd.record_export(f"{target.name}/{f}")
    finally:
        rd.release()
    print(f"wrote {target}/ (ROS 2 bag, MCAP storage: {info['messages']} messages on "
          f"{len(info['topics'])} topics); play it with `ros2 bag play {target}`")  # fmt: skip
    return 0
