"""A run's recording read by tools this project did not write: the MCAP
library for Python and its protobuf support decode the per-period channels
with the descriptors the file carries, nothing of flexloop's installed, and
what they decode is the run's trajectory.csv, value for value."""

import csv
import os

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def test_the_per_period_channels_decode_with_the_files_own_protobuf_schemas(cli, tmp_path):
    instance = f"py-rec-{os.getpid()}"
    run = cli(
        "run", "--case", "paper-case1", "--lockstep", "--duration", "0.2",
        "--no-plots", "--instance", instance, "--out", str(tmp_path / "run"),
    )
    assert run.returncode == 0, run.stderr
    with open(tmp_path / "run" / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 200
    states, topics = [], {}
    with open(tmp_path / "run" / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        per_period = ["/flexloop/state", "/flexloop/torque", "/flexloop/latency"]
        for schema, channel, _message, decoded in reader.iter_decoded_messages(topics=per_period):
            assert channel.message_encoding == "protobuf"
            assert schema.encoding == "protobuf"
            topics[channel.topic] = schema.name
            if channel.topic == "/flexloop/state":
                states.append(decoded)
    assert topics == {
        "/flexloop/state": "flexloop.State",
        "/flexloop/torque": "flexloop.Torque",
        "/flexloop/latency": "flexloop.Latency",
    }
    assert [s.seq for s in states] == list(range(200))
    for s, row in zip(states, rows):
        # Python's float() of the CSV's shortest round-trip text is the
        # very double the plant had.
        assert s.t == float(row["t_s"])
        assert list(s.q) == [float(row[f"q{i}"]) for i in (1, 2, 3)]
        assert list(s.torque) == [float(row[f"torque{i}"]) for i in (1, 2, 3)]
        n_flex = sum(1 for k in row if k.startswith("qf") and k[2:].isdigit())
        assert list(s.q_f) == [float(row[f"qf{i}"]) for i in range(1, n_flex + 1)]
