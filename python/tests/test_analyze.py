"""analyze(): `flexloop analyze --json`, value for value."""

import json

import flexloop
import pytest
from conftest import cli_error


@pytest.mark.parametrize(
    "mass, stiffness, elements",
    [(1.0, 1.25, 2), (0.3, 1.0, 2), (0.75, 1.25, 1)],
)
def test_analyze_equals_flexloop_analyze_json(mass, stiffness, elements, cli):
    proc = cli("analyze", "--mass-scale", str(mass), "--stiffness-scale", str(stiffness), "--elements", str(elements), "--samples", "41", "--json")
    assert proc.returncode == 0, proc.stderr
    expected = json.loads(proc.stdout)
    got = flexloop.analyze(mass, stiffness, elements=elements, samples=41)
    # json gives back the exact floats serde_json wrote (shortest round trip).
    assert got == expected
    assert len(got["samples"]) == 41


def test_the_defaults_are_the_clis(cli):
    proc = cli("analyze", "--json")
    assert proc.returncode == 0, proc.stderr
    assert flexloop.analyze() == json.loads(proc.stdout)


def test_the_analysis_predicts_instability_at_mass_0_3():
    # Issue 12's example: mass x 0.3 is "NOT positive".
    assert flexloop.analyze(0.3, 1.0)["positive_definite_along_path"] is False
    assert flexloop.analyze(0.5, 1.0)["positive_definite_along_path"] is True


@pytest.mark.parametrize("flag, kwargs", [("--mass-scale", {"mass_scale": 0.0}), ("--stiffness-scale", {"stiffness_scale": -1.0}), ("--samples", {"samples": 1})])
def test_bad_input_raises_valueerror_with_the_clis_message(flag, kwargs, cli):
    value = str(next(iter(kwargs.values())))
    expected = cli_error(cli("analyze", flag, value))
    with pytest.raises(ValueError) as e:
        flexloop.analyze(**kwargs)
    assert str(e.value) == expected


def test_an_unsupported_element_count_is_a_valueerror():
    with pytest.raises(ValueError, match="--elements must be 1, 2, 4 or 8, got 3"):
        flexloop.analyze(elements=3)
