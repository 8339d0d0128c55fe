"""sweep_point(), sweep_grid(), sweep_csv(): `flexloop sweep`'s points,
one at a time (the pieces the Dask example is made of)."""

import flexloop
import numpy as np
import pytest
from conftest import GRID, SHORT_CASE3, cli_error, parse_points_csv

def test_the_grid_is_the_clis(cli_sweep):
    text, _ = cli_sweep
    points = flexloop.sweep_grid(*GRID)
    assert len(points) == 8
    assert set(points) == set(parse_points_csv(text))


def test_each_point_equals_the_clis_row(cli_sweep):
    text, base = cli_sweep
    expected = parse_points_csv(text)
    for m, s, c in flexloop.sweep_grid(*GRID):
        got = flexloop.sweep_point(SHORT_CASE3, m, s, c)
        assert list(got) == flexloop.SWEEP_COLUMNS
        assert got == expected[(m, s, c)], (m, s, c)
    # The base as a path and as a dict give the same points.
    assert flexloop.sweep_point(base, 0.3, 1.0, False) == expected[(0.3, 1.0, False)]
    as_dict = flexloop.preset("paper-case3")
    as_dict["duration_s"] = 0.4
    assert flexloop.sweep_point(as_dict, 0.75, 1.25, True) == expected[(0.75, 1.25, True)]


def test_sweep_csv_writes_the_clis_lines(cli_sweep):
    text, _ = cli_sweep
    results = [flexloop.sweep_point(SHORT_CASE3, *p) for p in flexloop.sweep_grid(*GRID)]
    ours = flexloop.sweep_csv(results).splitlines()
    theirs = text.splitlines()
    assert ours[0] == theirs[0] == ",".join(flexloop.SWEEP_COLUMNS)
    # The CLI writes rows as they finish; the text of each is the same.
    assert sorted(ours[1:]) == sorted(theirs[1:])
    assert flexloop.sweep_csv([]).splitlines() == [theirs[0]]


def test_a_sweep_point_at_the_paper_case_is_the_simulation():
    r = flexloop.sweep_point(SHORT_CASE3, 0.75, 1.25, True)
    run = flexloop.simulate(SHORT_CASE3)

    tip_error = np.sqrt(((run["tip"] - run["tip_des"]) ** 2).sum(axis=1))
    assert r["diverged"] is False and r["diverged_at_s"] is None
    assert r["peak_tip_error_m"] == tip_error.max()
    assert r["final_tip_error_m"] == tip_error[-1]


@pytest.mark.parametrize("flag, value", [("--mass", "1:0.5:3"), ("--stiffness", "0:1:3"), ("--mass", "1:2:0"), ("--compensator", "maybe")])
def test_a_bad_grid_raises_valueerror_with_the_clis_message(flag, value, cli):
    expected = cli_error(cli("sweep", flag, value, "--out", "out"))
    kwargs = {"--mass": "mass", "--stiffness": "stiffness", "--compensator": "compensator"}
    with pytest.raises(ValueError) as e:
        flexloop.sweep_grid(**{kwargs[flag]: value})
    assert str(e.value) == expected


def test_a_point_whose_model_does_not_build_raises_valueerror():
    with pytest.raises(ValueError, match="the point mass x-1, stiffness x1"):
        flexloop.sweep_point("paper-case3", -1.0, 1.0, True)
