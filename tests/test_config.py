"""The gantry TOML schema: the beam given by EI and mass, or by a section and a material, with
hand formulas for the section properties; the errors name the key, counting list entries (and
[[links]] tables) from 1 as a person does."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import pytest

from flexmotion.io.errors import InputError
from flexmotion.io.gantry_config import load_gantry, load_gantry_config, parse_gantry_config

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gantry_chip_mounter.toml"
E_STEEL, RHO_STEEL = 210e9, 7850.0
ALU = {"E": 70e9, "rho": 2700.0}


def example_data() -> dict:
    return tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))


def with_beam(section: dict | None = None, material: dict | None = None, **direct) -> dict:
    """The example with its [beam] table replaced: length kept, plus the given keys."""
    data = example_data()
    beam = {"length": data["beam"]["length"], **direct}
    if section is not None:
        beam["section"] = section
    if material is not None:
        beam["material"] = material
    data["beam"] = beam
    return data


def message(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text
    return text


# --- the example itself ----------------------------------------------------------------------

def test_example_loads_with_its_numbers():
    cfg = load_gantry_config(EXAMPLE)
    g, req = cfg.gantry(), cfg.requirements_obj()
    assert g.length == pytest.approx(1.2105003285994373, rel=1e-15)
    assert g.EI == pytest.approx(714381.8640368738, rel=1e-15)
    assert g.beam.mass_per_length == pytest.approx(29.52480002166973, rel=1e-15)
    assert g.head_mass == 20.0 and g.travel == (0.0, 1.0)
    assert req.torque_limit == 500.0 and req.head_error_limit == pytest.approx(60e-6)
    assert math.isinf(cfg.analysis.betas[-1])
    assert g.carriage is not None


def test_parse_and_load_agree():
    assert parse_gantry_config(example_data()) == load_gantry_config(EXAMPLE)


# --- section alternatives --------------------------------------------------------------------

def _box(b, h, t):
    bi, hi = b - 2 * t, h - 2 * t
    return b * h - bi * hi, (b * h**3 - bi * hi**3) / 12


def _rectangle(b, h):
    return b * h, b * h**3 / 12


def _tube(D, t):
    Di = D - 2 * t
    return math.pi * (D**2 - Di**2) / 4, math.pi * (D**4 - Di**4) / 64


@pytest.mark.parametrize("section, area_and_I", [
    pytest.param({"shape": "box", "b": 0.0855, "h": 0.0855, "t": 0.013}, _box(0.0855, 0.0855, 0.013),
                 id="square-box"),
    pytest.param({"shape": "box", "b": 0.06, "h": 0.12, "t": 0.008}, _box(0.06, 0.12, 0.008),
                 id="tall-box"),
    pytest.param({"shape": "box", "b": 0.12, "h": 0.06, "t": 0.008}, _box(0.12, 0.06, 0.008),
                 id="flat-box"),
    pytest.param({"shape": "rectangle", "b": 0.05, "h": 0.1}, _rectangle(0.05, 0.1), id="rectangle"),
    pytest.param({"shape": "rectangle", "b": 0.1, "h": 0.05}, _rectangle(0.1, 0.05), id="rectangle-flat"),
    pytest.param({"shape": "tube", "D": 0.1, "t": 0.005}, _tube(0.1, 0.005), id="tube"),
    pytest.param({"shape": "tube", "D": 0.1, "t": 0.05}, (math.pi * 0.1**2 / 4, math.pi * 0.1**4 / 64),
                 id="solid-round-bar"),
])
def test_section_and_material_give_EI_and_mass(section, area_and_I):
    A, I = area_and_I
    cfg = parse_gantry_config(with_beam(section, {"E": E_STEEL, "rho": RHO_STEEL}))
    g = cfg.gantry()
    assert g.EI == pytest.approx(E_STEEL * I, rel=1e-12)
    assert g.beam.mass_per_length == pytest.approx(RHO_STEEL * A, rel=1e-12)


def test_bending_is_about_the_width_axis():
    """h is the depth in the bending plane: doubling h gives 8x EI, doubling b only 2x."""
    base = parse_gantry_config(with_beam({"shape": "rectangle", "b": 0.05, "h": 0.05}, ALU)).gantry().EI
    deep = parse_gantry_config(with_beam({"shape": "rectangle", "b": 0.05, "h": 0.1}, ALU)).gantry().EI
    wide = parse_gantry_config(with_beam({"shape": "rectangle", "b": 0.1, "h": 0.05}, ALU)).gantry().EI
    assert deep == pytest.approx(8 * base, rel=1e-12)
    assert wide == pytest.approx(2 * base, rel=1e-12)


def test_example_beam_is_about_the_stated_steel_box():
    """The example's comment: in steel its beam is a square box of 85.5 mm with 13.0 mm walls."""
    A, I = _box(0.0855, 0.0855, 0.013)
    data = example_data()
    assert E_STEEL * I == pytest.approx(data["beam"]["EI"], rel=0.01)
    assert RHO_STEEL * A == pytest.approx(data["beam"]["mass_per_length"], rel=0.01)


def test_section_from_toml_text(tmp_path):
    text = EXAMPLE.read_text(encoding="utf-8")
    old = ("EI = 714381.8640368738\nmass_per_length = 29.52480002166973\n")
    assert old in text
    text = text.replace(old, "section = { shape = \"box\", b = 0.1, h = 0.1, t = 0.01 }\n"
                             "material = { E = 210e9, rho = 7850 }\n")
    path = tmp_path / "box.toml"
    path.write_text(text, encoding="utf-8")
    A, I = _box(0.1, 0.1, 0.01)
    g = load_gantry_config(path).gantry()
    assert g.EI == pytest.approx(E_STEEL * I, rel=1e-12)
    assert g.beam.mass_per_length == pytest.approx(RHO_STEEL * A, rel=1e-12)


# --- section errors --------------------------------------------------------------------------

def test_EI_and_section_both_given_is_an_error():
    data = with_beam({"shape": "rectangle", "b": 0.05, "h": 0.1}, ALU, EI=1e5, mass_per_length=10.0)
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam: ")
    assert "not both" in message(exc)


def test_mass_with_section_is_an_error():
    data = with_beam({"shape": "rectangle", "b": 0.05, "h": 0.1}, ALU, mass_per_length=10.0)
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam: ")


@pytest.mark.parametrize("t", [0.05, 0.06, 0.2], ids=["t-half-side", "t-over-half", "t-over-side"])
@pytest.mark.parametrize("b, h", [(0.1, 0.1), (0.1, 0.3), (0.3, 0.1)], ids=["square", "tall", "flat"])
def test_box_wall_too_thick_is_an_error(b, h, t):
    """t >= half the smaller side leaves no hollow: an error naming beam.section, either when
    the file is parsed or when the model is built (the command line does both)."""
    data = with_beam({"shape": "box", "b": b, "h": h, "t": t}, {"E": E_STEEL, "rho": RHO_STEEL})
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml").gantry()
    assert "beam.section" in message(exc)
    assert "t" in message(exc).split("beam.section", 1)[1]


def test_tube_wall_over_radius_is_an_error():
    data = with_beam({"shape": "tube", "D": 0.1, "t": 0.06}, ALU)
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml").gantry()
    assert "beam.section" in message(exc)


def test_section_without_material_is_an_error():
    with pytest.raises(InputError) as exc:
        parse_gantry_config(with_beam({"shape": "rectangle", "b": 0.05, "h": 0.1}), "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam: ")
    assert "material" in message(exc)


def test_material_without_section_is_an_error():
    with pytest.raises(InputError) as exc:
        parse_gantry_config(with_beam(material=ALU), "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam: ")
    assert "section" in message(exc)


def test_neither_EI_nor_section_is_an_error():
    with pytest.raises(InputError) as exc:
        parse_gantry_config(with_beam(), "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam: ")


@pytest.mark.parametrize("section, key", [
    pytest.param({"shape": "box", "b": 0.1, "h": 0.1}, "t", id="box-without-t"),
    pytest.param({"shape": "tube", "D": 0.1}, "t", id="tube-without-t"),
    pytest.param({"shape": "rectangle", "b": 0.1}, "h", id="rectangle-without-h"),
    pytest.param({"shape": "rectangle", "b": 0.1, "h": 0.1, "t": 0.01}, "t", id="rectangle-with-t"),
    pytest.param({"shape": "tube", "D": 0.1, "t": 0.01, "b": 0.1}, "b", id="tube-with-b"),
])
def test_section_parameters_must_match_the_shape(section, key):
    with pytest.raises(InputError) as exc:
        parse_gantry_config(with_beam(section, ALU), "cfg.toml")
    assert message(exc).startswith("cfg.toml: beam.section: ")
    assert f"{key} is" in message(exc)


@pytest.mark.parametrize("section, material, key", [
    pytest.param({"shape": "hexagon", "b": 0.1}, ALU, "beam.section.shape", id="unknown-shape"),
    pytest.param({"shape": "box", "b": 0.1, "h": 0.1, "t": -0.01}, ALU, "beam.section.t", id="negative-t"),
    pytest.param({"shape": "box", "b": 0.1, "h": 0.1, "t": 0.01, "r": 0.002}, ALU, "beam.section.r", id="unknown-key"),
    pytest.param({"shape": "rectangle", "b": 0.1, "h": 0.1}, {"E": 0.0, "rho": 2700.0}, "beam.material.E",
                 id="zero-E"),
    pytest.param({"shape": "rectangle", "b": 0.1, "h": 0.1}, {"E": 70e9}, "beam.material.rho", id="missing-rho"),
])
def test_section_and_material_errors_name_the_key(section, material, key):
    with pytest.raises(InputError) as exc:
        parse_gantry_config(with_beam(section, material), "cfg.toml")
    assert message(exc).startswith(f"cfg.toml: {key}: ")


# --- numbers ---------------------------------------------------------------------------------

def test_int_where_float_expected_is_accepted(tmp_path):
    text = EXAMPLE.read_text(encoding="utf-8")
    assert "mass = 20.0 " in text and "torque_limit = 500.0" in text
    path = tmp_path / "ints.toml"
    path.write_text(text.replace("mass = 20.0 ", "mass = 20 ").replace("torque_limit = 500.0", "torque_limit = 500"),
                    encoding="utf-8")
    cfg = load_gantry_config(path)
    assert cfg.head.mass == 20.0 and cfg.requirements.torque_limit == 500.0
    assert cfg.gantry().head_mass == 20.0


def test_parse_int_in_dict_is_accepted():
    data = example_data()
    data["head"]["mass"] = 20
    data["beam"]["EI"] = 714382
    cfg = parse_gantry_config(data)
    assert cfg.head.mass == 20.0
    assert cfg.gantry().EI == 714382.0


@pytest.mark.parametrize("table, key, value", [
    pytest.param("head", "mass", True, id="bool-for-float"),
    pytest.param("head", "mass", "20", id="string-for-float"),
    pytest.param("analysis", "n_modes", 2.0, id="float-for-int"),
])
def test_other_types_are_not_coerced(table, key, value):
    data = example_data()
    data[table][key] = value
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml")
    assert message(exc).startswith(f"cfg.toml: {table}.{key}: ")


def test_parse_does_not_modify_its_input():
    data = example_data()
    before = copy.deepcopy(data)
    parse_gantry_config(data)
    assert data == before


# --- error paths as a person names them (issue 9, section 5) ---------------------------------

ARM_EXAMPLE = EXAMPLE.parent / "arm_paper.toml"


def arm_data() -> dict:
    return tomllib.loads(ARM_EXAMPLE.read_text(encoding="utf-8"))


def arm_message(data: dict) -> str:
    from flexmotion.io.arm_config import parse_arm_config
    with pytest.raises(InputError) as exc:
        parse_arm_config(data, "arm.toml")
    return message(exc)


def test_list_entries_are_counted_from_one():
    """[[links]] tables, list entries and a link's own cross-check: the second is number 2."""
    data = arm_data()
    data["links"][1]["area"] = -1.0
    assert arm_message(data).startswith("arm.toml: links.2.area: ")
    data = arm_data()
    data["links"][1] |= {"elements": 4, "modes": 9}
    assert arm_message(data).startswith("arm.toml: links.2: modes = 9 is more than the 8")
    data = arm_data()
    data["model"]["gravity"] = [0.0, 1e4]
    assert arm_message(data).startswith("arm.toml: model.gravity.2: ")
    data = example_data()
    data["analysis"]["betas"] = [0.0, -1.0]
    with pytest.raises(InputError) as exc:
        parse_gantry_config(data, "cfg.toml")
    assert message(exc).startswith("cfg.toml: analysis.betas.2: ")


def test_a_single_number_for_a_list_is_named_without_an_index():
    """ocp.position_weight = -1.0 (one number for every diagonal entry) is the key itself; a
    list names its entry."""
    data = arm_data()
    data["ocp"]["position_weight"] = -1.0
    assert arm_message(data).startswith("arm.toml: ocp.position_weight: Input should be greater than or equal to ")
    data["ocp"]["position_weight"] = [1.0, -1.0]
    assert arm_message(data).startswith("arm.toml: ocp.position_weight.2: ")


def test_describe_keeps_indices_it_cannot_place_in_the_data():
    """A location part that is not in the data (a union's tag) leaves the data behind: the
    indices after it are kept, counted from 1; without the data every index is kept."""
    from flexmotion.io.schema import describe
    err = {"type": "greater_than", "loc": ("a", "list[float]", 0), "msg": "Input should be greater than 0",
           "input": -1.0, "ctx": {"gt": 0.0}}
    assert describe(err, {"a": 5.0}) == "a.list[float].1: Input should be greater than 0 (got -1.0)"
    err = {"type": "greater_than_equal", "loc": ("w", 0), "msg": "x", "input": -1.0, "ctx": {"ge": 1e-10}}
    assert describe(err) == "w.1: Input should be greater than or equal to 1e-10 (got -1.0)"
    assert describe(err, {"w": -1.0}) == "w: Input should be greater than or equal to 1e-10 (got -1.0)"


# --- the loader: translation errors on one line, naming the file ---------------------------------

@pytest.mark.parametrize("section", [
    pytest.param('{ shape = "box", b = 0.1, h = 0.1, t = 0.06 }', id="box-wall-too-thick"),
    pytest.param('{ shape = "tube", D = 0.1, t = 0.06 }', id="tube-wall-over-radius"),
])
def test_the_loader_reports_what_the_translation_finds(tmp_path, section):
    """load_gantry builds every domain object: a section the schema accepts but the geometry
    refuses is an InputError from the loader itself, "FILE: beam.section: ..."."""
    text = EXAMPLE.read_text(encoding="utf-8").replace(
        "EI = 714381.8640368738\nmass_per_length = 29.52480002166973\n",
        f"section = {section}\nmaterial = {{ E = 70e9, rho = 2700 }}\n")
    path = tmp_path / "cfg.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as exc:
        load_gantry(path)
    assert message(exc).startswith(f"{path}: beam.section: "), message(exc)


def test_the_loader_gives_the_domain_objects_of_the_schema():
    cfg = load_gantry_config(EXAMPLE)
    case = load_gantry(EXAMPLE)
    assert case.gantry == cfg.gantry() and case.requirements == cfg.requirements_obj()
    assert case.analysis.betas == tuple(cfg.analysis.betas) and case.analysis.fe_elements == cfg.analysis.fe_elements
    assert case.dynamics == cfg.dynamic_setup() and case.beta == cfg.dynamics.beta
    assert case.inputs == cfg.model_dump() and case.title == cfg.title
