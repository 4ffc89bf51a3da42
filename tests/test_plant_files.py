import textwrap

import numpy as np
import pytest

from massprops_env.config import CONFIG_DIR
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world.population import CrewPopulation
from massprops_env.plant_files import load_named_plants, load_plants

EXAMPLE = CONFIG_DIR / "plants" / "example.yaml"
GOOD = """
plants:
  - name: table2
    inertia: [[50.07, 3.5, -7.4], [3.5, 52.66, 2.1], [-7.4, 2.1, 20.07]]
    com: [0.0486, 0.3034, 0.4346]
  - inertia: [[40.0, 0.0, 0.0], [0.0, 42.0, 0.0], [0.0, 0.0, 16.0]]
    com: [0.0, 0.3, 0.4]
"""


def _write(tmp_path, text: str):
    path = tmp_path / "plants.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_a_good_file_gives_its_plants_in_order(tmp_path):
    named = load_named_plants(_write(tmp_path, GOOD))
    assert [name for name, _ in named] == ["table2", "plant 1"]
    plants = load_plants(_write(tmp_path, GOOD))
    assert all(isinstance(p, MassProperties) for p in plants)
    np.testing.assert_array_equal(plants[0].inertia, TABLE2_INERTIA)
    np.testing.assert_allclose(plants[0].com, TABLE2_COM, rtol=0, atol=1e-15)  # cm * 1e-2
    np.testing.assert_array_equal(plants[1].principal_moments, [16.0, 40.0, 42.0])


def test_a_bare_list_is_a_plant_file_too(tmp_path):
    text = GOOD.replace("plants:\n", "").replace("\n  ", "\n")
    assert len(load_plants(_write(tmp_path, text))) == 2


def test_the_example_file_holds_table2_and_two_population_extremes():
    named = dict(load_named_plants(EXAMPLE))
    np.testing.assert_array_equal(named["table2"].inertia, TABLE2_INERTIA)
    extremes = dict(CrewPopulation().extreme_plants())
    for name in ("small/legs-straight/arms-down/no-item", "large/legs-flexed/arms-raised/item"):
        # The file rounds to 1 g m^2 and 0.1 mm.
        np.testing.assert_allclose(named[name].inertia, extremes[name].inertia, atol=5e-4)
        np.testing.assert_allclose(named[name].com, extremes[name].com, atol=5e-5)


BAD_PLANTS = [
    ("inertia: [[50.0, 3.5, 0], [3.0, 52.0, 0], [0, 0, 20.0]]", "symmetric"),
    ("inertia: [[50.0, 0, 0], [0, -52.0, 0], [0, 0, 20.0]]", "positive definite"),
    ("inertia: [[10.0, 0, 0], [0, 10.0, 0], [0, 0, 30.0]]", "triangle inequality"),
    ("inertia: [[50.0, 0, 0], [0, 52.0, 0]]", r"shape \(3, 3\)"),
    ("inertia: [[50.0, 0, 0], [0, 52.0], [0, 0, 20.0]]", r"shape \(3, 3\)"),
    ("inertia: 50.0", r"list of shape \(3, 3\)"),
    ("inertia: [[50.0, 0, 0], [0, heavy, 0], [0, 0, 20.0]]", "numbers, got 'heavy'"),
    ("inertia: [[50.0, 0, 0], [0, true, 0], [0, 0, 20.0]]", "numbers, got True"),
    ("inertia: [[50.0, 0, 0], [0, 1e1, 0], [0, 0, 20.0]]", "write 1.0e-2"),
    ("inertia: [[50.0, 0, 0], [0, .nan, 0], [0, 0, 20.0]]", "finite"),
]


@pytest.mark.parametrize(("line", "problem"), BAD_PLANTS)
def test_a_bad_inertia_names_the_file_the_plant_and_the_problem(tmp_path, line, problem):
    text = GOOD + f"  - name: crew b\n    {line}\n    com: [0.0, 0.3, 0.4]\n"
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=rf"{path}: plant 2 \('crew b'\).*{problem}"):
        load_plants(path)


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ("com: [0.0, 0.3]", r"com must have shape \(3,\)"),
        ("com: [0.0, 0.3, x]", "com must hold numbers"),
        ("mass: 250.0", "unknown key"),
        ("name: 7", "name must be a string"),
    ],
)
def test_a_bad_entry_is_named(tmp_path, entry, problem):
    inertia = "inertia: [[40.0, 0, 0], [0, 42.0, 0], [0, 0, 16.0]]"
    com = "" if entry.startswith("com") else "\n    com: [0.0, 0.3, 0.4]"
    text = GOOD + f"  - {inertia}{com}\n    {entry}\n"
    with pytest.raises(ValueError, match=rf"plant 2.*{problem}"):
        load_plants(_write(tmp_path, text))


def test_a_missing_key_is_named(tmp_path):
    text = GOOD + "  - name: crew c\n    com: [0.0, 0.3, 0.4]\n"
    with pytest.raises(ValueError, match=r"plant 2 \('crew c'\): missing key\(s\) inertia"):
        load_plants(_write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("plants: []\n", "empty"),
        ("[]\n", "empty"),
        ("crew: []\n", "unknown top-level key"),
        ("{}\n", "missing the top-level key 'plants'"),
        ("plants: 3\n", "a list of plants"),
        ("plants:\n  - 3\n", "plant 0 must be a mapping"),
        ("plants: [\n", "not valid YAML"),
    ],
)
def test_a_bad_file_is_named(tmp_path, text, problem):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=problem) as error:
        load_plants(path)
    assert str(path) in str(error.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"nowhere\.yaml"):
        load_plants(tmp_path / "nowhere.yaml")
