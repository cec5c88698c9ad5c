"""Scene files: every example loads, and bad keys, values and stage combinations are refused with the field named.

Pure Python: nothing here builds arrays or compiles.
"""

import dataclasses
import inspect
import re
import tomllib
from pathlib import Path

import pytest

from coupling import scene_config
from coupling.scene_config import (
    ConstantInflowConfig,
    DeckConfig,
    FaultConfig,
    InterfaceConfig,
    ParticleStageConfig,
    SceneConfig,
    SceneError,
    SWEStageConfig,
    WaterBlock,
    load_scene,
)

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
EXPECTED_STAGES = {
    "swe_only": ("swe",),
    "dam_break": ("tank",),
    "utatsu_seed_2d": ("structure", "deck"),
    "utatsu_seed_3d": ("structure", "deck"),
    "utatsu_multiscale_2d": ("swe", "runup", "structure", "deck"),
}


def raw(name: str) -> dict:
    """The parsed TOML of scenes/NAME.toml, to be mutated by a test."""
    return tomllib.loads((ROOT / "scenes" / f"{name}.toml").read_text())


def refused(mapping: dict) -> SceneError:
    with pytest.raises(SceneError) as info:
        SceneConfig.from_dict(mapping)
    return info.value


def test_the_examples_are_all_there():
    assert {path.stem for path in SCENES} == set(EXPECTED_STAGES)


@pytest.mark.parametrize("path", SCENES, ids=lambda path: path.stem)
def test_every_example_loads_and_round_trips(path):
    scene = load_scene(path)
    assert scene.name == path.stem
    assert scene.stages == EXPECTED_STAGES[path.stem]
    assert load_scene(str(path)) == scene
    assert load_scene(path.read_text()) == scene
    assert SceneConfig.from_dict(dataclasses.asdict(scene)) == scene
    hash(scene)  # a static argument of jax.jit


def test_multiscale_chain_resolves_defaults_and_clocks():
    scene = load_scene(ROOT / "scenes" / "utatsu_multiscale_2d.toml")
    runup, structure = scene.particles
    assert scene.source == "swe" and scene.finest is structure
    assert structure.spacing < runup.spacing
    assert scene.stage_duration(1) == scene.duration
    assert scene.stage_duration(0) == structure.start + scene.duration
    assert scene.swe.duration == scene.swe.interface.start + scene.stage_duration(0)
    assert runup.origin == (0.0, 0.0) and structure.origin == (260.0, 11.6)
    assert runup.bed_height(100.0) == pytest.approx(5.8)
    assert runup.bed_height(-1.0) == 0.0 and runup.bed_height(5000.0) == 11.6


def test_seed_cases_use_a_constant_inflow():
    for name in ("utatsu_seed_2d", "utatsu_seed_3d"):
        scene = load_scene(ROOT / "scenes" / f"{name}.toml")
        assert scene.source == "inflow" and scene.swe is None
        assert (scene.inflow.surface, scene.inflow.velocity, scene.inflow.front) == (15.0, 10.0, 30.0)
        assert scene.deck.density == 2450.0
    assert load_scene(ROOT / "scenes" / "utatsu_seed_3d.toml").particles[0].dim == 3


def test_deck_y_defaults_to_the_middle_of_the_width_in_3d():
    mapping = raw("utatsu_seed_3d")
    del mapping["deck"]["y"]
    scene = SceneConfig.from_dict(mapping)
    assert scene.deck.y == 0.5 * scene.particles[0].width


def test_interface_bed_height_defaults_to_the_stage_bed():
    mapping = raw("utatsu_multiscale_2d")
    del mapping["swe"]["interface"]["z_bed"]
    assert SceneConfig.from_dict(mapping).swe.interface.z_bed == 0.0


def test_scalar_origin_is_x_and_integers_become_floats():
    mapping = raw("utatsu_multiscale_2d")
    mapping["particles"][1]["origin"] = 260
    mapping["particles"][1]["bed"] = [[0, 12], [80, 12]]
    mapping["particles"][1]["initial_water"] = {"x": [0, 75], "z": [12, 13]}
    stage = SceneConfig.from_dict(mapping).particles[1]
    assert stage.origin == (260.0, 0.0) and isinstance(stage.origin[0], float)


def test_direct_construction_equals_the_file():
    scene = load_scene(ROOT / "scenes" / "dam_break.toml")
    built = SceneConfig(
        name="dam_break",
        dim=2,
        duration=2.0,
        particles=(
            ParticleStageConfig(
                name="tank",
                spacing=0.05,
                length=4.0,
                height=2.5,
                initial_water=WaterBlock(x=(0.0, 1.0), z=(0.0, 2.0)),
            ),
        ),
    )
    assert built == scene and built.source is None


def test_single_particles_table_is_one_stage():
    text = """
    [scene]
    name = "tank"
    duration = 1.0
    [particles]
    name = "tank"
    spacing = 0.1
    length = 2.0
    height = 1.0
    initial_water = { x = [0.0, 0.5], z = [0.0, 0.5] }
    """
    assert load_scene(text).stages == ("tank",)


# ---------------------------------------------------------------------------------------------- refusals


def _set(path: str, value):
    """A mutation setting the dotted ``path`` (with [i] indices) of a parsed scene."""
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]

    def mutate(mapping):
        target = mapping
        for key in keys[:-1]:
            target = target.setdefault(key, {}) if isinstance(target, dict) else target[key]
        target[keys[-1]] = value

    return mutate


def _drop(path: str):
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]

    def mutate(mapping):
        target = mapping
        for key in keys[:-1]:
            target = target[key]
        del target[keys[-1]]

    return mutate


UNKNOWN_KEYS = [
    ("utatsu_multiscale_2d", "particles[1].spacng"),
    ("utatsu_multiscale_2d", "particles[0].initial_water.w"),
    ("utatsu_multiscale_2d", "swe.fault.dipp"),
    ("utatsu_multiscale_2d", "swe.interface.zbed"),
    ("utatsu_multiscale_2d", "swe.coast.shelf_dpth"),
    ("utatsu_multiscale_2d", "swe.cellsize"),
    ("utatsu_seed_2d", "inflow.speed"),
    ("utatsu_seed_2d", "deck.colour"),
    ("utatsu_seed_2d", "scene.title"),
    ("utatsu_seed_2d", "bridge"),
]


@pytest.mark.parametrize(("name", "path"), UNKNOWN_KEYS, ids=[path for _, path in UNKNOWN_KEYS])
def test_unknown_keys_are_refused_with_their_path(name, path):
    mapping = raw(name)
    _set(path, 1.0)(mapping)
    error = refused(mapping)
    assert error.field == path
    assert str(error).startswith(f"{path}: unknown")
    assert "allowed:" in str(error)


def test_unknown_key_message_lists_the_allowed_keys():
    mapping = raw("utatsu_multiscale_2d")
    mapping["particles"][1]["spacng"] = 0.2
    message = str(refused(mapping))
    assert message.startswith("particles[1].spacng: unknown key; allowed: bed, cell_capacity, cfl,")


def test_out_of_range_message_names_field_range_and_value():
    mapping = raw("utatsu_multiscale_2d")
    mapping["particles"][0]["spacing"] = -1
    assert str(refused(mapping)) == "particles[0].spacing: must lie in (0, 10] m, got -1"


BAD_VALUES = [
    ("utatsu_multiscale_2d", "swe.cell_size", 5.0, "must lie in [10, 5000] m"),
    ("utatsu_multiscale_2d", "swe.manning", -0.01, "must lie in [0, 0.2]"),
    ("utatsu_multiscale_2d", "swe.fault.dip", 95.0, "must lie in (0, 90] deg"),
    ("utatsu_multiscale_2d", "swe.fault.x", 1.0e6, "must lie in the grid's"),
    ("utatsu_multiscale_2d", "swe.interface.normal", "north", "must be one of"),
    ("utatsu_multiscale_2d", "swe.extent", [0.0, 100.0, 0.0, 100.0], "at least 3 cells"),
    ("utatsu_multiscale_2d", "swe.transect", "yes", "must be true or false"),
    ("utatsu_multiscale_2d", "swe.coast.shelf_depth", -5.0, "shelf_depth"),
    ("utatsu_multiscale_2d", "particles[0].bed", [[0.0, 0.0], [0.0, 1.0]], "x must increase"),
    ("utatsu_multiscale_2d", "particles[0].initial_water.x", [0.0, 2000.0], "must lie in [0, 420] m"),
    ("utatsu_multiscale_2d", "particles[0].initial_water.z", [3.0, 1.0], "low < high"),
    ("utatsu_seed_2d", "scene.dim", 4, "must lie in [2, 3]"),
    ("utatsu_seed_2d", "scene.dim", 2.0, "must be an integer"),
    ("utatsu_seed_2d", "scene.duration", 0.0, "must lie in (0, 86400] s"),
    ("utatsu_seed_2d", "scene.name", "my scene", "names output files"),
    ("utatsu_seed_2d", "inflow.velocity", -10.0, "must lie in (0, 100] m/s"),
    ("utatsu_seed_2d", "inflow.surface", 50.0, "below the stage's height"),
    ("utatsu_seed_2d", "inflow.front", 100.0, "must lie in (face, outflow]"),
    ("utatsu_seed_2d", "particles[0].spacing", "0.25", "must be a finite number"),
    ("utatsu_seed_2d", "particles[0].spacing", True, "must be a finite number"),
    ("utatsu_seed_2d", "particles[0].outflow", 90.0, "must lie in (face, length]"),
    ("utatsu_seed_2d", "particles[0].height", 0.5, "at least 4 spacings"),
    ("utatsu_seed_2d", "particles[0].kernel", "gauss", "'cubic', 'wendland'"),
    ("utatsu_seed_2d", "particles[0].free_surface", "flagged", "'held', 'deficit'"),
    ("utatsu_seed_2d", "particles[0].ppe_max_iterations", 1.5, "must be an integer"),
    ("utatsu_seed_2d", "particles[0].cfl", 0.3, "must not exceed cfl_limit"),
    ("utatsu_seed_2d", "particles[0].name", "Structure", "lower-case"),
    ("utatsu_seed_2d", "particles[0].name", "deck", "reserved"),
    ("utatsu_seed_2d", "deck.poisson_ratio", 0.5, "must lie in [0, 0.5)"),
    ("utatsu_seed_2d", "deck.differentiation", "both", "'reverse', 'forward'"),
    ("utatsu_seed_2d", "deck.x", 100.0, "between the face and the outflow"),
    ("utatsu_seed_2d", "deck.y", 1.0, "only in 3D"),
    ("utatsu_seed_3d", "deck.y", 50.0, "must lie in (0, width)"),
]


@pytest.mark.parametrize(
    ("name", "path", "value", "message"), BAD_VALUES, ids=[f"{path}={value!r}" for _, path, value, _ in BAD_VALUES]
)
def test_bad_values_are_refused_with_the_field_and_range(name, path, value, message):
    mapping = raw(name)
    _set(path, value)(mapping)
    error = refused(mapping)
    assert error.field.startswith(path), str(error)
    assert message in str(error)


def _two_structures(mapping):
    mapping["particles"].append(dict(mapping["particles"][1], name="detail", spacing=0.1))


BAD_COMBINATIONS = [
    ("no stage", "dam_break", _drop("particles"), "scene", "no stage"),
    (
        "inflow and swe",
        "utatsu_multiscale_2d",
        _set("inflow", {"surface": 5.0, "velocity": 1.0, "front": 30.0}),
        "inflow",
        "not both",
    ),
    (
        "inflow without particles",
        "swe_only",
        _set("inflow", {"surface": 5.0, "velocity": 1.0, "front": 30.0}),
        "inflow",
        "feeds a particle stage",
    ),
    ("deck without particles", "swe_only", _set("deck", {"x": 40.0}), "deck", "needs a particle stage"),
    ("three particle stages", "utatsu_multiscale_2d", _two_structures, "particles", "at most two"),
    (
        "fine not finer",
        "utatsu_multiscale_2d",
        _set("particles[1].spacing", 4.0),
        "particles[1].spacing",
        "smaller than particles[0].spacing",
    ),
    (
        "fine outside coarse",
        "utatsu_multiscale_2d",
        _set("particles[1].origin", [1150.0, 3.8]),
        "particles[1].origin",
        "must lie inside particles[0]'s domain",
    ),
    (
        "fine bed off the coarse bed",
        "utatsu_multiscale_2d",
        _set("particles[1].origin", [260.0, 1.0]),
        "particles[1].bed",
        "beds must agree",
    ),
    (
        "origin on the first stage",
        "utatsu_seed_2d",
        _set("particles[0].origin", [5.0, 0.0]),
        "particles[0].origin",
        "only a fine stage",
    ),
    (
        "start on the first stage",
        "utatsu_seed_2d",
        _set("particles[0].start", 1.0),
        "particles[0].start",
        "only a fine stage",
    ),
    ("no water at all", "dam_break", _drop("particles[0].initial_water"), "particles[0].initial_water", "required"),
    ("swe feeding without interface", "utatsu_multiscale_2d", _drop("swe.interface"), "swe.interface", "required"),
    (
        "interface without particles",
        "swe_only",
        _set("swe.interface", {"x": 3000.0, "y": 0.0, "start": 100.0}),
        "swe.interface",
        "only with [[particles]]",
    ),
    ("swe too short", "utatsu_multiscale_2d", _set("swe.duration", 1000.0), "swe.duration", "must cover"),
    ("swe-only duration differs", "swe_only", _set("swe.duration", 100.0), "swe.duration", "scene's duration"),
    (
        "interface bed off the stage bed",
        "utatsu_multiscale_2d",
        _set("swe.interface.z_bed", 3.0),
        "swe.interface.z_bed",
        "must match particles[0]'s bed",
    ),
    ("width in 2D", "utatsu_seed_2d", _set("particles[0].width", 40.0), "particles[0].width", "only in 3D"),
    ("no width in 3D", "utatsu_seed_3d", _drop("particles[0].width"), "particles[0].width", "required in 3D"),
    ("dim 3 with a 2D stage", "utatsu_seed_2d", _set("scene.dim", 3), "particles[0].width", "required in 3D"),
    (
        "duplicate stage names",
        "utatsu_multiscale_2d",
        _set("particles[1].name", "runup"),
        "particles[1].name",
        "already",
    ),
    (
        "missing required key",
        "utatsu_seed_2d",
        _drop("particles[0].spacing"),
        "particles[0].spacing",
        "required key missing",
    ),
    ("missing fault", "swe_only", _drop("swe.fault"), "swe.fault", "required key missing"),
    ("missing scene name", "swe_only", _drop("scene.name"), "scene.name", "required key missing"),
]


@pytest.mark.parametrize(
    ("name", "mutate", "field", "message"),
    [case[1:] for case in BAD_COMBINATIONS],
    ids=[case[0] for case in BAD_COMBINATIONS],
)
def test_bad_combinations_are_refused_with_the_field(name, mutate, field, message):
    mapping = raw(name)
    mutate(mapping)
    error = refused(mapping)
    assert error.field == field, str(error)
    assert message in str(error)


def test_invalid_toml_is_a_scene_error():
    with pytest.raises(SceneError, match="invalid TOML"):
        load_scene("[scene\nname = 1")


def test_missing_file_is_file_not_found():
    with pytest.raises(FileNotFoundError):
        load_scene("scenes/no_such_scene.toml")


# ---------------------------------------------------------------------------------------------- deck geometry


def test_deck_geometry_without_the_bridge_module_stays_plain_numbers(monkeypatch):
    monkeypatch.setattr(scene_config, "bridge_span_class", lambda: None)
    mapping = raw("utatsu_seed_2d")
    mapping["deck"]["geometry"] = {"deck_bottom_height": 9, "girder_depth": 1.5}
    scene = SceneConfig.from_dict(mapping)
    assert scene.deck.geometry == (("deck_bottom_height", 9.0), ("girder_depth", 1.5))
    assert scene.deck.geometry_values() == {"deck_bottom_height": 9.0, "girder_depth": 1.5}
    assert SceneConfig.from_dict(dataclasses.asdict(scene)) == scene
    mapping["deck"]["geometry"] = {"girder_depth": "deep"}
    assert refused(mapping).field == "deck.geometry.girder_depth"
    mapping["deck"]["geometry"] = {}
    assert SceneConfig.from_dict(mapping).deck.geometry is None


@pytest.mark.skipif(scene_config.bridge_span_class() is None, reason="coupling.bridge not present")
def test_deck_geometry_is_a_bridge_span_with_the_deck_density():
    span_class = scene_config.bridge_span_class()
    mapping = raw("utatsu_seed_2d")
    mapping["deck"]["density"] = 2500.0
    mapping["deck"]["geometry"] = {"deck_bottom_height": 9.0}
    deck = SceneConfig.from_dict(mapping).deck
    assert isinstance(deck.geometry, span_class)
    assert deck.geometry.deck_bottom_height == 9.0 and deck.geometry.density == 2500.0
    mapping["deck"]["geometry"] = {"deck_bottom_hight": 9.0}
    error = refused(mapping)
    assert error.field == "deck.geometry.deck_bottom_hight" and "unknown key" in str(error)
    mapping["deck"]["geometry"] = {"density": 2000.0}
    assert refused(mapping).field == "deck.geometry.density"
    mapping["deck"]["geometry"] = {"deck_bottom_height": 50.0}
    assert refused(mapping).field.startswith("deck.geometry")


# ---------------------------------------------------------------------------------------------- agreement


def _defaults(cls) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def test_particle_options_have_the_defaults_of_isphconfig_and_default_params():
    from sphjax import ISPHConfig, default_params

    stage_defaults = _defaults(ParticleStageConfig)
    isph_defaults = _defaults(ISPHConfig)
    assert set(scene_config.ISPH_OPTIONS) <= set(isph_defaults)
    for name in scene_config.ISPH_OPTIONS:
        assert stage_defaults[name] == isph_defaults[name], name
    signature = inspect.signature(default_params).parameters
    for name in scene_config.PARAMS_OPTIONS:
        assert stage_defaults[name] == signature[name].default, name


def test_fault_keys_are_the_fields_of_swe_fault():
    from swe import Fault

    assert [f.name for f in dataclasses.fields(FaultConfig)] == [f.name for f in dataclasses.fields(Fault)]


def test_deck_options_have_the_defaults_of_rigid_params_and_rigid_config():
    from coupling import RigidConfig, rigid_params

    deck_defaults = _defaults(DeckConfig)
    signature = inspect.signature(rigid_params).parameters
    deck = DeckConfig(x=1.0)
    for name, value in deck.rigid_params_options().items():
        assert value == signature[name].default, name
    rigid_defaults = _defaults(RigidConfig)
    for name in scene_config.RIGID_OPTIONS:
        assert deck_defaults[name] == rigid_defaults[name], name


def test_every_key_is_documented():
    text = (ROOT / "docs" / "scenes.md").read_text()
    classes = (
        SceneConfig,
        SWEStageConfig,
        FaultConfig,
        InterfaceConfig,
        ConstantInflowConfig,
        ParticleStageConfig,
        WaterBlock,
        DeckConfig,
    )
    missing = [
        f"{cls.__name__}.{field.name}"
        for cls in classes
        for field in dataclasses.fields(cls)
        if f"`{field.name}`" not in text
    ]
    assert not missing, missing
