"""simulate(): the CLI's trajectory bit for bit, every form of scenario,
and bad scenarios with the CLI's message."""

import json
import pathlib
import threading

import flexloop
import numpy as np
import pytest
from conftest import assert_bits_equal, cli_error, read_trajectory_csv

CSV_GROUPS = ["t_s", "q", "qd", "qf", "qfd", "tip", "tip_vel", "tip_des", "tip_vel_des", "q_des", "qd_des", "torque", "stage", "plant_mode"]

SHORT_TOML = """name = "short"
duration_s = 0.4

[controller]
mass_scale = 0.8
stiffness_scale = 1.1

[robust]
enabled = true
"""

SHORT_DICT = {
    "name": "short",
    "duration_s": 0.4,
    "controller": {"mass_scale": 0.8, "stiffness_scale": 1.1},
    "robust": {"enabled": True},
}


def assert_equals_cli_csv(run: dict, csv_path: pathlib.Path) -> None:
    expected = read_trajectory_csv(csv_path)
    assert sorted(expected) == sorted(CSV_GROUPS)
    for name in CSV_GROUPS:
        assert_bits_equal(run[name], expected[name], name)


def assert_runs_equal(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        assert_bits_equal(a[name].astype(np.float64), b[name].astype(np.float64), name)


@pytest.mark.parametrize("case", ["paper-case1", "paper-case3", "paper-case3-fine"])
def test_a_preset_equals_flexloop_sim_bit_for_bit(case, cli, tmp_path):
    proc = cli("sim", "--case", case, "--out", "out", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    run = flexloop.simulate(case)
    assert run["t_s"].shape == (3000,)
    assert run["q"].shape == (3000, 3)
    assert run["stage"].dtype == np.uint8
    assert_equals_cli_csv(run, tmp_path / "out" / "trajectory.csv")


def test_a_dict_a_toml_text_and_a_file_give_the_clis_run(cli, tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_TOML)
    proc = cli("sim", "--scenario", str(path), "--out", "out", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    from_dict = flexloop.simulate(SHORT_DICT)
    assert from_dict["t_s"].shape == (400,)
    assert_equals_cli_csv(from_dict, tmp_path / "out" / "trajectory.csv")
    assert_runs_equal(from_dict, flexloop.simulate(SHORT_TOML))
    assert_runs_equal(from_dict, flexloop.simulate(str(path)))
    assert_runs_equal(from_dict, flexloop.simulate(path))


def test_a_preset_dict_changed_and_run_differs_only_where_it_should():
    s = flexloop.preset("paper-case2")
    assert s["name"] == "paper-case2"
    assert_runs_equal(flexloop.simulate(s), flexloop.simulate("paper-case2"))
    s["duration_s"] = 0.5
    s["controller"]["mass_scale"] = 0.5
    changed = flexloop.simulate(s)
    assert changed["t_s"].shape == (500,)
    baseline = flexloop.simulate("paper-case2")
    # Same reference, another computed model: the desired path agrees, the
    # torques do not.
    assert_bits_equal(changed["tip_des"], baseline["tip_des"][:500], "tip_des")
    assert not np.array_equal(changed["torque"], baseline["torque"][:500])


def test_presets_are_the_clis_cases(cli):
    # The CLI names its built-in cases when refusing an unknown one.
    message = cli_error(cli("sim", "--case", "no-such-case", "--no-plots"))
    listed = message.split("(built in: ", 1)[1].rstrip(")").split(", ")
    assert flexloop.presets() == listed
    assert "paper-case1" in listed and "paper-case3-fine" in listed
    assert flexloop.DEFAULT_CASE in flexloop.presets()


BAD_FILES = {
    "unknown key": 'name = "x"\nfoo = 1\n',
    "wrong type": 'name = "x"\nrate_hz = "fast"\n',
    "bad element count": 'name = "x"\nelements = 3\n',
    "bad rate": 'name = "x"\nrate_hz = 0.0\n',
    "not toml": "name = \n",
}


@pytest.mark.parametrize("what", sorted(BAD_FILES))
def test_a_bad_scenario_file_raises_valueerror_with_the_clis_message(what, cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_FILES[what])
    expected = cli_error(cli("sim", "--scenario", str(path), "--out", "out", "--no-plots"))
    with pytest.raises(ValueError) as e:
        flexloop.simulate(str(path))
    assert str(e.value) == expected
    assert not (tmp_path / "out").exists()


def test_an_unknown_case_raises_valueerror_with_the_clis_message(cli):
    expected = cli_error(cli("sim", "--case", "paper-case9", "--no-plots"))
    with pytest.raises(ValueError) as e:
        flexloop.simulate("paper-case9")
    assert str(e.value) == expected
    assert "built in: paper-case1" in expected


def test_a_missing_file_raises_valueerror_with_the_clis_message(cli, tmp_path):
    missing = tmp_path / "missing.toml"
    expected = cli_error(cli("sim", "--scenario", str(missing), "--no-plots"))
    with pytest.raises(ValueError) as e:
        flexloop.simulate(missing)
    assert str(e.value) == expected


def test_a_bad_dict_or_a_wrong_type_is_refused():
    with pytest.raises(ValueError, match="foo"):
        flexloop.simulate({"name": "x", "foo": 1})
    with pytest.raises(ValueError, match="elements"):
        flexloop.simulate({"name": "x", "elements": 3})
    with pytest.raises(TypeError, match="dict, a str or a path"):
        flexloop.simulate(42)


def test_a_bad_choice_in_a_dict_names_its_key_in_one_line():
    for table, key, value in [
        ("plant", "integrator", "euler"),
        ("plant", "control", "often"),
        ("plant", "hub3", "loose"),
        ("trajectory", "branch", "sideways"),
        ("robust", "layer", "thick"),
        ("controller", "tip_velocity", "guessed"),
    ]:
        with pytest.raises(ValueError) as e:
            flexloop.simulate({"name": "x", table: {key: value}})
        msg = str(e.value)
        assert msg.startswith(f"scenario dict: `{table}.{key}`: "), msg
        assert value in msg and "\n" not in msg, msg
    with pytest.raises(ValueError) as e:
        flexloop.simulate({"name": "x", "controller": {"arm": {"hub3": "loose"}}})
    assert "`controller.arm.hub3`" in str(e.value)


def test_threads_simulate_side_by_side_and_agree():
    # The GIL is released while simulating; results must not depend on it.
    results = [None, None]

    def work(i):
        results[i] = flexloop.simulate(SHORT_DICT)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert_runs_equal(results[0], results[1])
    assert_runs_equal(results[0], flexloop.simulate(SHORT_DICT))


def test_simulate_with_summary_gives_the_clis_summary_json(cli, tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_TOML)
    proc = cli("sim", "--scenario", str(path), "--out", "out", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    expected = json.loads((tmp_path / "out" / "summary.json").read_text())
    run, summary = flexloop.simulate_with_summary(str(path))
    assert summary == expected
    assert summary["mode"] == "offline" and summary["cycles"] == 400
    assert_equals_cli_csv(run, tmp_path / "out" / "trajectory.csv")
