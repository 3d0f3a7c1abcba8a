"""``uvms export --to mcap``: a ROS 2 bag read back with rosbags (every message against the
trajectory) and with mcap's own reader."""

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from uvms.bag import quaternion_zyx, run_signals
from uvms.cli import main
from uvms.runs.run import run_scenario

CASES = {
    "paper-sim": ["simulation.duration=0.3", "analysis.steady_from=0.1",
                  "trajectory.truncate=true"],
    "bluerov2-alpha5": ["simulation.duration=0.3", "analysis.steady_from=0.1",
                        "trajectory.truncate=true"],
}  # fmt: skip


def test_quaternion_matches_pinocchio():
    rng = np.random.default_rng(4)
    for _ in range(20):
        phi, theta, psi = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = pin.rpy.rpyToMatrix(phi, theta, psi)  # R_z(yaw) R_y(pitch) R_x(roll)
        q = pin.Quaternion(R)
        ours = np.array(quaternion_zyx(phi, theta, psi))
        ref = np.array([q.x, q.y, q.z, q.w])
        assert np.allclose(ours, ref, atol=1e-12) or np.allclose(ours, -ref, atol=1e-12)


@pytest.mark.parametrize("name", sorted(CASES))
def test_bag_reads_back_message_for_message(tmp_path, name):
    run_scenario(name, tmp_path / "run", CASES[name], figures=False)
    assert main(["export", str(tmp_path / "run"), "--to", "mcap"]) == 0
    bag = tmp_path / "run" / "rosbag2"
    sig = run_signals(tmp_path / "run")
    rows, names = len(sig["t"]), sig["names"]
    nv = len(sig["vehicle"])
    veh = {d: i for i, d in enumerate(names[:nv])}

    def vpart(arr, k):
        return [float(arr[k, veh[d]]) if d in veh else 0.0 for d in
                ("x", "y", "z", "phi", "theta", "psi")]  # fmt: skip

    ts = get_typestore(Stores.ROS2_HUMBLE)
    seen = {}
    with Reader(bag) as r:
        t0 = r.start_time
        for conn, stamp, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            k = seen.get(conn.topic, 0)
            seen[conn.topic] = k + 1
            ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec if hasattr(
                msg, "header") else stamp  # fmt: skip
            assert stamp == ns == t0 + int(round(sig["t"][k] * 1e9)), conn.topic
            topic = conn.topic
            if topic.startswith("/uvms/odometry"):
                z = sig["zeta"] if topic == "/uvms/odometry" else sig["zeta_d"]
                x, y, zz, ph, th, ps = vpart(z, k)
                p, o = msg.pose.pose.position, msg.pose.pose.orientation
                assert (p.x, p.y, p.z) == (x, y, zz)
                assert (o.x, o.y, o.z, o.w) == quaternion_zyx(ph, th, ps)
                if topic == "/uvms/odometry":
                    u = vpart(sig["xi"], k)
                    tw = msg.twist.twist
                    assert [tw.linear.x, tw.linear.y, tw.linear.z] == u[:3]
                    assert [tw.angular.x, tw.angular.y, tw.angular.z] == u[3:]
            elif topic.startswith("/uvms/joint_states"):
                assert list(msg.name) == names[nv:]
                if topic == "/uvms/joint_states":
                    want = (sig["zeta"], sig["xi"], sig["tau"])
                else:
                    want = (sig["zeta_d"], sig["zeta_d_dot"], sig["tau_cmd"])
                for got, arr in zip((msg.position, msg.velocity, msg.effort), want, strict=True):
                    assert np.array_equal(got, arr[k, nv:])
            elif topic.startswith("/uvms/wrench"):
                arr = sig["tau_cmd"] if topic.endswith("commanded") else sig["tau"]
                w = msg.wrench
                got = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
                assert got == vpart(arr, k)
            elif topic.startswith("/uvms/end_effector"):
                arr = sig["ee"] if topic == "/uvms/end_effector" else sig["ee_d"]
                assert [msg.point.x, msg.point.y, msg.point.z] == list(arr[k])
            elif topic == "/uvms/thrust":
                assert np.array_equal(msg.data, sig["thrust"][k])
            else:
                raise AssertionError(f"unexpected topic {topic}")
    topics = {"/uvms/odometry", "/uvms/odometry/desired", "/uvms/joint_states",
              "/uvms/joint_states/desired", "/uvms/wrench/commanded", "/uvms/wrench/applied",
              "/uvms/end_effector", "/uvms/end_effector/desired"}  # fmt: skip
    if name == "bluerov2-alpha5":
        topics.add("/uvms/thrust")
        assert sig["thrust"].shape[1] == 8 and nv == 6
    assert set(seen) == topics and all(v == rows for v in seen.values()), seen
    # mcap's own reader agrees on channels, schemas and counts
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.statistics.message_count == rows * len(topics)
    assert {c.topic for c in summary.channels.values()} == topics
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    # the manifest lists the bag's files
    import json

    exports = json.loads((tmp_path / "run" / "manifest.json").read_text())["exports"]
    assert {e["name"] for e in exports} == {"rosbag2/metadata.yaml", "rosbag2/rosbag2.mcap"}
    assert main(["export", str(tmp_path / "run"), "--to", "mcap"]) == 2  # exists: refused
