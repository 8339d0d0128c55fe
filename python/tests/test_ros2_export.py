"""`flexloop export ros2` read by tools this project did not write: the
`rosbags` library opens the bag directory and deserializes every message
with its own ROS 2 type store; `mcap-ros2-support` decodes the bag's MCAP
with the schemas the file carries; yourdfpy loads the URDF and its forward
kinematics are the model's. What they read is the run's trajectory.csv,
value for value."""

import csv
import json
import os

import numpy as np
import pytest
import yourdfpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

JOINTS = ["joint1", "joint2", "joint3"]


@pytest.fixture(scope="module")
def exported(flexloop_bin, tmp_path_factory):
    """A 0.3 s lockstep run of paper case 1 exported at 100 Hz: (run dir,
    bag dir, export's stdout)."""
    import subprocess

    d = tmp_path_factory.mktemp("ros2")
    instance = f"py-ros2-{os.getpid()}"
    run = subprocess.run(
        [str(flexloop_bin), "run", "--case", "paper-case1", "--lockstep", "--duration", "0.3",
         "--no-plots", "--instance", instance, "--out", str(d / "run")],
        capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stderr
    export = subprocess.run(
        [str(flexloop_bin), "export", "ros2", str(d / "run" / "run.mcap"), "--out", str(d / "bag"), "--tf-rate", "100"],
        capture_output=True, text=True, timeout=300,
    )
    assert export.returncode == 0, export.stderr
    return d / "run", d / "bag", export.stdout


def trajectory(run_dir):
    with open(run_dir / "trajectory.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_rosbags_reads_every_message_with_its_own_type_store(exported):
    run_dir, bag, _ = exported
    rows = trajectory(run_dir)
    assert len(rows) == 300
    store = get_typestore(Stores.ROS2_HUMBLE)
    by_topic = {}
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/robot_description": "std_msgs/msg/String",
            "/tf_static": "tf2_msgs/msg/TFMessage",
            "/joint_states": "sensor_msgs/msg/JointState",
            "/flexloop/joint_states_desired": "sensor_msgs/msg/JointState",
            "/tf": "tf2_msgs/msg/TFMessage",
            "/flexloop/tip": "geometry_msgs/msg/PointStamped",
            "/flexloop/tip_desired": "geometry_msgs/msg/PointStamped",
            "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        }
        # rosbags parses each topic's offered QoS from metadata.yaml.
        durability = {c.topic: [q.durability for q in c.ext.offered_qos_profiles] for c in reader.connections}
        for topic, d in durability.items():
            latched = topic in ("/robot_description", "/tf_static")
            want = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
            assert d == [want], (topic, d)
        for connection, timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            by_topic.setdefault(connection.topic, []).append((timestamp, msg))
    states = by_topic["/joint_states"]
    assert len(states) == len(rows)
    for (stamp, js), row in zip(states, rows):
        assert list(js.name) == JOINTS
        # The very doubles of trajectory.csv (shortest round-trip text,
        # parsed exactly by float()).
        assert list(js.position) == [float(row[f"q{i}"]) for i in (1, 2, 3)]
        assert list(js.velocity) == [float(row[f"qd{i}"]) for i in (1, 2, 3)]
        assert list(js.effort) == [float(row[f"torque{i}"]) for i in (1, 2, 3)]
        # Header stamp and log time are one.
        assert js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec == stamp
    desired = by_topic["/flexloop/joint_states_desired"]
    assert [list(m.position) for _, m in desired] == [[float(r[f"q_des{i}"]) for i in (1, 2, 3)] for r in rows]
    tips = by_topic["/flexloop/tip"]
    assert [[m.point.x, m.point.y, m.point.z] for _, m in tips] == [[float(r[f"tip_{a}"]) for a in "xyz"] for r in rows]
    # /tf at 100 Hz of a 0.3 s run: every 10th state.
    assert len(by_topic["/tf"]) == 30
    urdf = by_topic["/robot_description"][0][1].data
    assert urdf.startswith("<?xml") and "flexloop_arm" in urdf
    levels = [s.level for _, m in by_topic.get("/diagnostics", []) for s in m.status]
    assert levels and all(lv in (0, 1, 2) for lv in levels)


def test_mcap_ros2_decodes_the_bag_with_its_own_schemas(exported):
    run_dir, bag, _ = exported
    files = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    assert len(files) == 1
    rows = trajectory(run_dir)
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        counts, tf, period_at = {}, [], {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/joint_states":
                period_at[message.log_time] = counts[channel.topic] - 1
            if channel.topic == "/tf":
                tf.append((message.log_time, decoded))
    assert counts["/joint_states"] == len(rows)
    # The transforms chained from the base to the tip put the tip where
    # the plant's kinematics did, bent links and all.
    # At 100 Hz of a 1 kHz run: every 10th period, on the grid.
    assert [period_at[t] for t, _ in tf] == list(range(0, len(rows), 10))
    for k, (stamp, m) in enumerate(tf):
        pose = np.eye(4)
        for t in m.transforms:
            q = t.transform.rotation
            x, y, z, w = q.x, q.y, q.z, q.w
            r = np.array([
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ])
            step = np.eye(4)
            step[:3, :3] = r
            step[:3, 3] = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
            pose = pose @ step
        assert m.transforms[-1].child_frame_id == "tip"
        row = rows[period_at[stamp]]
        want = np.array([float(row[f"tip_{a}"]) for a in "xyz"])
        assert np.abs(pose[:3, 3] - want).max() < 1e-12, (k, pose[:3, 3], want)


def test_the_urdf_loads_in_yourdfpy_and_its_kinematics_are_the_models(cli, tmp_path):
    proc = cli("urdf", "--case", "paper-case1")
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "arm.urdf"
    path.write_text(proc.stdout)
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False)
    assert [j for j in robot.actuated_joint_names if j in JOINTS] == JOINTS
    for q in ([0.0, 0.0, 0.0], [0.3, -0.4, 1.1], [-2.9, 1.2, -0.7]):
        cfg = {name: 0.0 for name in robot.actuated_joint_names}
        cfg.update(dict(zip(JOINTS, q)))
        robot.update_cfg(cfg)
        tip = robot.get_transform(frame_to="tip", frame_from="base_link")[:3, 3]
        model = cli("model", "--case", "paper-case1", "--q=" + ",".join(map(repr, q)), "--json")
        assert model.returncode == 0, model.stderr
        want = np.array(json.loads(model.stdout)["tip_position"])
        assert np.abs(tip - want).max() < 1e-12, (q, tip, want)


def test_an_existing_directory_is_not_overwritten(exported, cli):
    run_dir, bag, _ = exported
    before = sorted(p.name for p in bag.iterdir())
    proc = cli("export", "ros2", str(run_dir / "run.mcap"), "--out", str(bag))
    assert proc.returncode == 2, proc.stderr
    assert "exists" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in bag.iterdir()) == before
