import dataclasses
import re

import numpy as np
import pytest

import shapeservo_gym
from shapeservo_gym.presets import (
    PRESETS,
    ArticulatedWallet,
    ElasticCable,
    LinearSponge,
    NHBeam,
    PlasticFolder,
    RigidBox,
    check_stability,
    make_preset,
    stability_numbers,
)
from shapeservo_gym.sim import Scene

DT = 1.0 / 300.0


def test_presets_cover_the_paper_objects_in_order():
    assert tuple(PRESETS) == shapeservo_gym.OBJECT_NAMES
    for name, cls in PRESETS.items():
        preset = make_preset(name)
        assert isinstance(preset, cls) and preset.name == name
        assert preset.rigid is (cls is RigidBox)


@pytest.mark.parametrize("name", list(PRESETS))
def test_defaults_are_stable_at_the_default_substep(name):
    c = check_stability(make_preset(name), DT)
    assert 0.0 <= c <= 1.0


def test_sizes_match_the_spec_table():
    assert (ElasticCable().length, ElasticCable().width) == (0.5, 0.02)
    assert (LinearSponge().length, LinearSponge().width) == (0.4, 0.06)
    assert (PlasticFolder().length, PlasticFolder().width) == (0.35, 0.08)
    assert NHBeam().length == 0.45 and set(NHBeam().joint_pattern) == {"S", "F"}
    assert ArticulatedWallet().n_panels in (2, 3)
    assert len(ArticulatedWallet().link_lengths()) == ArticulatedWallet().n_panels
    assert (RigidBox().length, RigidBox().width) == (0.3, 0.1)


def test_make_preset_overrides_and_errors():
    assert make_preset("ElasticCable", n_links=20).n_links == 20
    with pytest.raises(ValueError, match="^name must be one of.*ElasticCable.*LinearSponge"):
        make_preset("Rope")
    with pytest.raises(ValueError, match="did you mean 'RigidBox'"):
        make_preset("RigidBx")
    with pytest.raises(TypeError, match="^name must be a str"):
        make_preset(None)
    with pytest.raises(TypeError, match="lenght"):
        make_preset("ElasticCable", lenght=0.4)


def test_presets_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ElasticCable().length = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (ElasticCable, {"length": -0.5}, "length"),
        (ElasticCable, {"width": float("nan")}, "width"),
        (ElasticCable, {"n_links": 0}, "n_links"),
        (ElasticCable, {"bend_stiffness": -1.0}, "bend_stiffness"),
        (ElasticCable, {"rest_curvature": float("inf")}, "rest_curvature"),
        (ElasticCable, {"grasp_inset": 0.3}, "grasp_inset"),
        (PlasticFolder, {"mass": 0.0}, "mass"),
        (NHBeam, {"joint_pattern": "SSF"}, "joint_pattern"),
        (NHBeam, {"joint_pattern": "SSSFFFSSFFFSSX"}, "joint_pattern"),
        (NHBeam, {"soft_stiffness": -0.1}, "soft_stiffness"),
        (ArticulatedWallet, {"n_panels": 4}, "n_panels"),
        (ArticulatedWallet, {"grasp_inset": 0.1}, "grasp_inset"),
        (ArticulatedWallet, {"hinge_damping": -1.0}, "hinge_damping"),
        (LinearSponge, {"n_rungs": 1}, "n_rungs"),
        (LinearSponge, {"min_spacing": 1.2}, "min_spacing"),
        (LinearSponge, {"axial_stiffness": -3.0}, "axial_stiffness"),
        (LinearSponge, {"grasp_span": 0.1}, "grasp_span"),
    ],
)
def test_validation_names_the_field(cls, kwargs, field):
    with pytest.raises(ValueError, match=f"^{cls.__name__}.{field}"):
        cls(**kwargs)


@pytest.mark.parametrize(
    ("cls", "field"),
    [
        (ElasticCable, "length"),
        (ElasticCable, "grasp_inset"),
        (ElasticCable, "bend_damping"),
        (ElasticCable, "rest_curvature"),
        (RigidBox, "chamfer"),
        (NHBeam, "stiff_damping"),
        (ArticulatedWallet, "hinge_rest_angle"),
        (LinearSponge, "max_spacing"),
        (LinearSponge, "diagonal_damping"),
    ],
)
@pytest.mark.parametrize(
    ("bad", "error"),
    [(True, TypeError), ("0.1", TypeError), (None, TypeError), (0.1j, TypeError), (float("nan"), ValueError)],
    ids=["bool", "str", "None", "complex", "nan"],
)
def test_real_fields_follow_the_validation_rule(cls, field, bad, error):
    with pytest.raises(error, match=f"^{cls.__name__}.{field} must"):
        cls(**{field: bad})


@pytest.mark.parametrize(
    ("cls", "field"), [(ElasticCable, "n_links"), (ArticulatedWallet, "n_panels"), (LinearSponge, "n_rungs")]
)
@pytest.mark.parametrize("bad", [2.0, True, "3", None])
def test_int_fields_reject_other_types(cls, field, bad):
    with pytest.raises(TypeError, match=f"^{cls.__name__}.{field} must be an int"):
        cls(**{field: bad})


def test_fields_are_stored_in_their_canonical_type():
    cable = ElasticCable(length=np.float32(0.5), n_links=np.int64(20), bend_damping=0)
    assert type(cable.length) is float and type(cable.n_links) is int and type(cable.bend_damping) is float
    assert cable == ElasticCable(length=float(np.float32(0.5)), n_links=20, bend_damping=0.0)
    with pytest.raises(TypeError, match="^NHBeam.joint_pattern must be a str"):
        NHBeam(joint_pattern=list("SSSFFFSSFFFSSS"))
    with pytest.raises(ValueError, match=r"^ArticulatedWallet.n_panels must be an int >= 2 and <= 3"):
        ArticulatedWallet(n_panels=1)


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (0.0, ValueError),
        (-DT, ValueError),
        (float("inf"), ValueError),
        (True, TypeError),
        ("1/300", TypeError),
        (None, TypeError),
    ],
)
def test_bad_substep_raises(bad, error):
    for call in (stability_numbers, check_stability):
        with pytest.raises(error, match="^substep_dt must"):
            call(ElasticCable(), bad)


def test_spec_example_chain_is_rejected():
    # SPEC section 2: a 40-link, 0.5 m chain of 5 g links with k = 0.2 N m/rad tore apart at 1/300 s.
    chain = ElasticCable(n_links=40, mass=40 * 0.005, bend_stiffness=0.2)
    numbers = {(label, kind): c for label, kind, c in stability_numbers(chain, DT)}
    # The SPEC's c = 4.4 counts one spring: that is an end link; an interior link carries two (c = 6.2).
    assert numbers[("link 0", "rotary")] == pytest.approx(4.4, abs=0.05)
    assert numbers[("link 5", "rotary")] == pytest.approx(4.4 * 2**0.5, abs=0.05)
    with pytest.raises(ValueError, match=r"c = 6\.19 > 1 at link 1 \(rotary"):
        check_stability(chain, DT)
    # k = 0.02 (the SPEC's "held" chain, c = 1.4 at an end link) is still beyond the c <= 1 margin.
    with pytest.raises(ValueError, match="c = 1.96"):
        check_stability(ElasticCable(n_links=40, mass=0.2, bend_stiffness=0.02), DT)


def test_too_stiff_springs_are_rejected_and_a_smaller_substep_accepts_them():
    stiff_folder = PlasticFolder(bend_stiffness=0.5)
    with pytest.raises(ValueError, match="c = .* rotary"):
        check_stability(stiff_folder, DT)
    assert check_stability(stiff_folder, DT / 4.0) <= 1.0
    with pytest.raises(ValueError, match="linear"):
        check_stability(LinearSponge(axial_stiffness=200.0), DT)


def test_scene_runs_the_stability_check():
    with pytest.raises(ValueError, match=re.escape("c = ")):
        Scene(ElasticCable(bend_stiffness=0.2))


def test_derived_quantities():
    cable = ElasticCable()
    assert cable.link_length * cable.n_links == pytest.approx(cable.length)
    assert cable.link_moment == pytest.approx(cable.link_mass * (cable.link_length**2 + cable.width**2) / 12)
    assert len(cable.joint_stiffness()) == len(cable.rest_angles()) == cable.n_links - 1
    beam = NHBeam()
    assert sum(beam.stiff_joints()) == beam.joint_pattern.count("S")
    assert max(beam.joint_stiffness()) == 10 * min(beam.joint_stiffness())
    sponge = LinearSponge()
    assert sponge.spacing * (sponge.n_rungs - 1) == pytest.approx(sponge.length)
    assert sponge.bend_stiffness == pytest.approx(2 * sponge.axial_stiffness * (sponge.width / 2) ** 2)
    assert RigidBox().joint_stiffness() == () and RigidBox().link_lengths() == (0.3,)
    wallet = ArticulatedWallet()
    assert sum(wallet.link_lengths()) == pytest.approx(wallet.length)
    assert sum(wallet.link_masses()) == pytest.approx(wallet.mass)
    with pytest.raises(TypeError, match="n_links"):
        make_preset("RigidBox", n_links=2)
