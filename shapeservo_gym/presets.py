"""The six object presets (SI units) and the build-time spring stability check.

Pure frozen dataclasses, no Pymunk: :mod:`shapeservo_gym.sim.objects` turns a preset into bodies and
constraints. Every physical constant of an object is a field here, with its unit. Presets reject unknown
keys (``TypeError``) and validate their values in ``__post_init__`` with :mod:`shapeservo_gym.validation`
(``TypeError`` for a wrong type, ``ValueError`` for a bad value, the message starting with ``Class.field``).

Two structures cover the six objects:

* **chains** of rigid rectangular links (width ``width``) joined at their ends by pivots, each pivot
  carrying a ``DampedRotarySpring`` of stiffness ``k_j`` (N m/rad), damping ``d_j`` (N m s/rad) and rest
  angle ``r_j`` (rad): :class:`ElasticCable`, :class:`PlasticFolder`, :class:`NHBeam` (equal links),
  :class:`ArticulatedWallet` (2-3 panels) and :class:`RigidBox` (one link);
* a **ladder** of rigid cross-section "rungs" joined by axial and diagonal springs:
  :class:`LinearSponge`.

Stability (SPEC section 2). A spring integrated explicitly at the substep ``dt`` is stable while
``omega dt < 2``; for a body of mass ``m`` carrying springs of summed stiffness ``k_node`` the fastest mode
has ``omega^2 = 2 k_node / m`` (exact for a uniform chain), so the number

    c = dt * sqrt(2 k_node / m)        (linear springs)
    c = dt * sqrt(2 kappa_node / I)    (rotation: rotary springs plus linear springs times lever arm^2)

must stay ``<= 1`` (a factor 2 of margin). :func:`check_stability` computes it for every body.

Masses. The table is seen from above (no gravity) and its friction is viscous damping proportional to
mass, so scaling an object's masses and spring constants together leaves its motion unchanged; what the
mass does set is the ratio ``grasp_max_force / m``. The masses below are realistic for the sizes and keep
that ratio low enough for Pymunk's iterative solver (the same 20 N grasp on a 30 g cable tore the chain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from shapeservo_gym.config import check_fields
from shapeservo_gym.validation import check_choice, check_int, check_real

#: Bounds of ``check_real`` for a length, mass, stiffness... that must be > 0.
_POSITIVE: dict[str, Any] = {"low": 0.0, "low_open": True}


@dataclass(frozen=True)
class StabilityNode:
    """One body as the stability check sees it (see module docstring)."""

    label: str  #: which body, e.g. ``"link 3"``
    mass: float  #: m (kg)
    moment: float  #: I about the centre of mass (kg m^2)
    k_linear: float  #: summed stiffness of the linear springs attached (N/m)
    k_rotary: float  #: summed rotary stiffness, incl. linear springs times lever arm^2 (N m/rad)


@dataclass(frozen=True)
class ObjectPreset:
    """Fields shared by all objects.

    The object lies along its local x axis, centred on its pose. Each gripper holds the object at a
    *grasp point* ``grasp_inset`` from a tip: position locked with a force of at most ``grasp_max_force``
    (N), rotation with a torque of at most ``grasp_max_force * grasp_span`` (N m); the grasp strain is
    measured at two anchors ``grasp_span`` apart around the grasp point.
    """

    #: Paper experiment name; also the key in :data:`PRESETS`.
    name: ClassVar[str] = ""
    #: True only for the rigid box (the env uses it to draw SE(2) goals).
    rigid: ClassVar[bool] = False

    length: float = 0.5  #: tip-to-tip length at rest (m)
    width: float = 0.02  #: width of the strip seen from above (m)
    mass: float = 0.03  #: total mass (kg)
    grasp_inset: float = 0.0  #: distance from a tip to its grasp point, along the axis (m)
    grasp_span: float = 0.016  #: distance between the two anchors of one grasp (m)

    def __post_init__(self) -> None:
        check_fields(self, check_real, "length", "width", "mass", "grasp_span", **_POSITIVE)
        check_fields(self, check_real, "grasp_inset", low=0.0)
        if self.grasp_inset > self.length / 2.0:
            raise ValueError(
                f"{type(self).__name__}.grasp_inset must be <= length/2 = {self.length / 2.0}, got {self.grasp_inset}"
            )

    def stability_nodes(self) -> tuple[StabilityNode, ...]:
        """Every body with its mass, moment and attached spring stiffness (for :func:`check_stability`)."""
        raise NotImplementedError


@dataclass(frozen=True)
class ChainPreset(ObjectPreset):
    """A chain of rigid rectangles (width ``width``) joined at their ends by pivots + rotary springs.

    Link ``i`` has length :meth:`link_lengths` ``[i]``, mass :meth:`link_masses` ``[i]`` and moment
    ``I_i = m_i (l_i^2 + width^2) / 12`` (kg m^2). Joint ``j`` (between links ``j`` and ``j+1``) has a rotary
    spring with stiffness :meth:`joint_stiffness` ``[j]``, damping :meth:`joint_damping` ``[j]`` and rest
    angle :meth:`rest_angles` ``[j]``. The chain is built in its rest shape, so it starts in equilibrium.

    ``chamfer`` (m) cuts the outline's corner at the second tip on the right-hand side by a 45 degree
    chamfer of that leg length (a clipped corner, a label or a tapered flap). It breaks the mirror
    symmetry of a rectangular outline, whose odd Hu invariants phi_3..phi_7 would otherwise vanish and
    turn the paper's log-Hu features s1..s7 into logs of pixel noise. It changes the seen outline only;
    mass and moments are those of the full rectangles.
    """

    chamfer: float = 0.0  #: leg length of the corner chamfer at the second tip (m), 0 for none

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_real, "chamfer", low=0.0)
        if self.chamfer > 0.9 * self.width:
            raise ValueError(f"{type(self).__name__}.chamfer must be <= 0.9 * width, got {self.chamfer}")

    def link_lengths(self) -> tuple[float, ...]:
        """Length of each link along the chain (m); they add up to ``length``."""
        raise NotImplementedError

    def link_masses(self) -> tuple[float, ...]:
        """Mass of each link (kg); by default ``mass`` shared in proportion to length."""
        return tuple(self.mass * length / self.length for length in self.link_lengths())

    def link_moments(self) -> tuple[float, ...]:
        """Moment of inertia of each link about its centre, ``m (l^2 + w^2) / 12`` (kg m^2)."""
        masses, lengths = self.link_masses(), self.link_lengths()
        return tuple(m * (length**2 + self.width**2) / 12.0 for m, length in zip(masses, lengths))

    def joint_stiffness(self) -> tuple[float, ...]:
        """Rotary stiffness of each of the ``n - 1`` joints (N m/rad)."""
        return ()

    def joint_damping(self) -> tuple[float, ...]:
        """Rotary damping of each joint (N m s/rad)."""
        return ()

    def rest_angles(self) -> tuple[float, ...]:
        """Rest angle of each joint, link ``j+1`` relative to link ``j`` (rad, counter-clockwise > 0)."""
        return ()

    def stability_nodes(self) -> tuple[StabilityNode, ...]:
        """Each link with the summed stiffness of the rotary springs at its two ends."""
        k = self.joint_stiffness()
        masses, moments = self.link_masses(), self.link_moments()
        n = len(masses)
        nodes = []
        for i in range(n):
            k_rot = (k[i - 1] if i > 0 else 0.0) + (k[i] if i < n - 1 else 0.0)
            nodes.append(StabilityNode(f"link {i}", masses[i], moments[i], 0.0, k_rot))
        return tuple(nodes)


@dataclass(frozen=True)
class EqualLinkChain(ChainPreset):
    """A chain of ``n_links`` equal links: ``l = length / n_links``, ``m = mass / n_links``."""

    n_links: int = 24  #: number of rigid links

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_int, "n_links", low=2)

    @property
    def link_length(self) -> float:
        """Length of one link, ``length / n_links`` (m)."""
        return self.length / self.n_links

    @property
    def link_mass(self) -> float:
        """Mass of one link (kg)."""
        return self.mass / self.n_links

    @property
    def link_moment(self) -> float:
        """Moment of inertia of one link about its centre, ``m (l^2 + w^2) / 12`` (kg m^2)."""
        return self.link_mass * (self.link_length**2 + self.width**2) / 12.0

    def link_lengths(self) -> tuple[float, ...]:
        """``length / n_links`` for every link (m)."""
        return (self.link_length,) * self.n_links


@dataclass(frozen=True)
class UniformChainPreset(EqualLinkChain):
    """A chain with the same spring at every joint and a constant rest curvature."""

    bend_stiffness: float = 2e-3  #: rotary stiffness of every joint (N m/rad)
    bend_damping: float = 8e-5  #: rotary damping of every joint (N m s/rad)
    #: built-in curvature at rest (rad/m); > 0 turns the centre line counter-clockwise from the first
    #: tip to the second, so with the chord along +x the middle sags towards -y
    rest_curvature: float = 0.1

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_real, "bend_stiffness", "bend_damping", low=0.0)
        check_fields(self, check_real, "rest_curvature")

    def joint_stiffness(self) -> tuple[float, ...]:
        """``bend_stiffness`` at every joint (N m/rad)."""
        return (float(self.bend_stiffness),) * (self.n_links - 1)

    def joint_damping(self) -> tuple[float, ...]:
        """``bend_damping`` at every joint (N m s/rad)."""
        return (float(self.bend_damping),) * (self.n_links - 1)

    def rest_angles(self) -> tuple[float, ...]:
        """``rest_curvature * link_length`` at every joint (rad)."""
        return (float(self.rest_curvature) * self.link_length,) * (self.n_links - 1)


@dataclass(frozen=True)
class ElasticCable(UniformChainPreset):
    """Thick cable, 0.5 m x 0.02 m, 120 g (a 2 cm rubber cable): inextensible, low bending stiffness.

    24 links of 20.8 mm joined by pivots; rotary springs ``k = 2e-3 N m/rad`` (c = 0.51), i.e. a bending
    stiffness ``EI = k l = 4.2e-5 N m^2``, so on the damped table the cable is drag-dominated: pushed from
    both ends it buckles into a wave (third clamped mode) rather than one arch. A small built-in curvature
    (0.1 rad/m, a 3 mm sag over the length) makes that deterministic.
    """

    name: ClassVar[str] = "ElasticCable"

    length: float = 0.5
    width: float = 0.02
    mass: float = 0.12
    grasp_inset: float = 0.5 / 48  #: grasp at the centre of the end link (m)
    grasp_span: float = 0.016
    n_links: int = 24
    bend_stiffness: float = 2e-3
    bend_damping: float = 8e-5
    rest_curvature: float = 0.1


@dataclass(frozen=True)
class PlasticFolder(UniformChainPreset):
    """Wide thin plastic sheet, 0.35 m x 0.08 m, 50 g: high bending stiffness.

    10 links of 35 mm; the wide links (``I = 3.2e-6 kg m^2``) allow ``k = 0.05 N m/rad`` (c = 0.84),
    ``EI = 1.75e-3 N m^2``, 42 times the cable's: pushed from both ends it bows into a single smooth arch
    (towards -y, the side of its built-in 0.1 rad/m sag) and it keeps its shape when swung.
    """

    name: ClassVar[str] = "PlasticFolder"

    length: float = 0.35
    width: float = 0.08
    mass: float = 0.05
    grasp_inset: float = 0.0175  #: grasp at the centre of the end link (m)
    grasp_span: float = 0.03
    n_links: int = 10
    bend_stiffness: float = 0.05
    bend_damping: float = 2e-3
    rest_curvature: float = 0.1


@dataclass(frozen=True)
class NHBeam(EqualLinkChain):
    """Non-homogeneous beam, 0.45 m x 0.04 m, 240 g: stiff and soft sections.

    15 links of 30 mm. ``joint_pattern`` has one letter per joint (``n_links - 1``): ``"S"`` a stiff
    joint (``stiff_stiffness``), ``"F"`` a flexible one (``soft_stiffness``, 10x softer). The default
    ``"SSSFFFSSFFFSSS"`` gives stiff-soft-stiff-soft-stiff sections along the length (joints at
    0.03-0.09 m stiff, 0.12-0.18 soft, 0.21-0.24 stiff, 0.27-0.33 soft, 0.36-0.42 stiff).
    """

    name: ClassVar[str] = "NHBeam"

    length: float = 0.45
    width: float = 0.04
    mass: float = 0.24
    grasp_inset: float = 0.015  #: grasp at the centre of the end link (m)
    grasp_span: float = 0.02
    n_links: int = 15
    joint_pattern: str = "SSSFFFSSFFFSSS"  #: per joint, "S" stiff or "F" flexible
    stiff_stiffness: float = 0.06  #: rotary stiffness of an "S" joint (N m/rad)
    soft_stiffness: float = 0.006  #: rotary stiffness of an "F" joint (N m/rad)
    stiff_damping: float = 2.4e-3  #: rotary damping of an "S" joint (N m s/rad)
    soft_damping: float = 2.4e-4  #: rotary damping of an "F" joint (N m s/rad)
    rest_curvature: float = 0.1  #: built-in curvature at rest (rad/m)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_real, "stiff_stiffness", "soft_stiffness", "stiff_damping", "soft_damping", low=0.0)
        check_fields(self, check_real, "rest_curvature")
        pattern = self.joint_pattern
        if not isinstance(pattern, str):
            raise TypeError(f"NHBeam.joint_pattern must be a str, got {type(pattern).__name__} {pattern!r}")
        if len(pattern) != self.n_links - 1 or set(pattern) - {"S", "F"}:
            raise ValueError(
                f"NHBeam.joint_pattern must be a string of n_links - 1 = {self.n_links - 1} letters "
                f"'S' (stiff) or 'F' (flexible), got {pattern!r}"
            )

    def stiff_joints(self) -> tuple[bool, ...]:
        """True for each stiff joint."""
        return tuple(c == "S" for c in self.joint_pattern)

    def joint_stiffness(self) -> tuple[float, ...]:
        """Per joint: ``stiff_stiffness`` or ``soft_stiffness`` (N m/rad)."""
        return tuple(float(self.stiff_stiffness if s else self.soft_stiffness) for s in self.stiff_joints())

    def joint_damping(self) -> tuple[float, ...]:
        """Per joint: ``stiff_damping`` or ``soft_damping`` (N m s/rad)."""
        return tuple(float(self.stiff_damping if s else self.soft_damping) for s in self.stiff_joints())

    def rest_angles(self) -> tuple[float, ...]:
        """``rest_curvature * link_length`` at every joint (rad)."""
        return (float(self.rest_curvature) * self.link_length,) * (self.n_links - 1)


@dataclass(frozen=True)
class ArticulatedWallet(ChainPreset):
    """Tri-fold wallet, 0.33 m x 0.09 m, 90 g: 2-3 rigid panels joined by weak hinges.

    Each panel is one rigid link, each hinge a pivot with a weak rotary spring and damper; a small rest
    angle (0.02 rad per hinge) makes compression fold it deterministically. The shape changes only at
    the hinges. A planar linkage clamped at both end panels is constrained: with ``n_panels = 3`` the
    grippers have 5 free directions out of 6 (the hinge points, fixed in the gripper frames, must stay one
    panel length apart), with 2 panels 4; motion along the others strains the grasp.
    """

    name: ClassVar[str] = "ArticulatedWallet"

    length: float = 0.33
    width: float = 0.09
    mass: float = 0.09
    grasp_inset: float = 0.03  #: grasp 3 cm in from each tip (m)
    grasp_span: float = 0.04
    chamfer: float = 0.03  #: the flap's clipped corner (m), see :class:`ChainPreset`
    n_panels: int = 3  #: number of rigid panels (2 or 3)
    hinge_stiffness: float = 2e-3  #: rotary stiffness of a hinge (N m/rad)
    hinge_damping: float = 2e-3  #: rotary damping of a hinge (N m s/rad)
    hinge_rest_angle: float = 0.02  #: rest angle of every hinge (rad)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_int, "n_panels", low=2, high=3)
        check_fields(self, check_real, "hinge_stiffness", "hinge_damping", low=0.0)
        check_fields(self, check_real, "hinge_rest_angle")
        if self.grasp_inset + self.grasp_span / 2.0 > self.panel_length:
            raise ValueError(
                f"ArticulatedWallet.grasp_inset + grasp_span/2 must lie on the end panel "
                f"(<= {self.panel_length}), got {self.grasp_inset + self.grasp_span / 2.0}"
            )

    @property
    def panel_length(self) -> float:
        """Length of one panel, ``length / n_panels`` (m)."""
        return self.length / self.n_panels

    def link_lengths(self) -> tuple[float, ...]:
        """``panel_length`` per panel (m)."""
        return (self.panel_length,) * self.n_panels

    def joint_stiffness(self) -> tuple[float, ...]:
        """``hinge_stiffness`` at every hinge (N m/rad)."""
        return (float(self.hinge_stiffness),) * (self.n_panels - 1)

    def joint_damping(self) -> tuple[float, ...]:
        """``hinge_damping`` at every hinge (N m s/rad)."""
        return (float(self.hinge_damping),) * (self.n_panels - 1)

    def rest_angles(self) -> tuple[float, ...]:
        """``hinge_rest_angle`` at every hinge (rad)."""
        return (float(self.hinge_rest_angle),) * (self.n_panels - 1)


@dataclass(frozen=True)
class RigidBox(ChainPreset):
    """One rigid box, 0.3 m x 0.1 m, 200 g, grasped 3 cm in from each end (a one-link chain).

    One corner is clipped (``chamfer``, 4 cm): an exact rectangle is mirror-symmetric, so its odd Hu
    invariants vanish and the paper's s1..s7 would be logs of pixel noise (``docs/design_notes.md``).
    """

    name: ClassVar[str] = "RigidBox"
    rigid: ClassVar[bool] = True

    length: float = 0.3
    width: float = 0.1
    mass: float = 0.2
    grasp_inset: float = 0.03
    grasp_span: float = 0.04
    chamfer: float = 0.04  #: one clipped corner (m), so that phi_3..phi_7 do not vanish; see ChainPreset

    def link_lengths(self) -> tuple[float, ...]:
        """The box is one link of length ``length`` (m)."""
        return (float(self.length),)


@dataclass(frozen=True)
class LinearSponge(ObjectPreset):
    """Thick foam strip, 0.4 m x 0.06 m, 30 g: soft in bending and compressible along its axis.

    ``n_rungs`` rigid cross-sections ("rungs", length ``width`` across the strip), ``a = length /
    (n_rungs - 1)`` apart, carry the mass as two node masses at their faces (``m = mass / n_rungs``,
    ``I = m (width/2)^2``). Neighbouring rungs are joined by two axial springs (top and bottom faces,
    ``axial_stiffness``), two crossed diagonal springs (``diagonal_stiffness``, shear) and a hard slide
    joint between their centres that stops compression at ``min_spacing * a`` and tension at
    ``max_spacing * a``. Bending is the differential stretch of the two faces: per joint
    ``k_bend = 2 k_axial (width/2)^2`` (N m/rad). The grasp anchors lie across the end rung.
    """

    name: ClassVar[str] = "LinearSponge"

    length: float = 0.4
    width: float = 0.06
    mass: float = 0.03
    grasp_inset: float = 0.0  #: the grippers hold the end faces (m)
    grasp_span: float = 0.04  #: anchors across the end rung (m)
    n_rungs: int = 11  #: number of rigid cross-sections
    axial_stiffness: float = 6.0  #: stiffness of one face spring between neighbouring rungs (N/m)
    diagonal_stiffness: float = 10.0  #: stiffness of one diagonal spring (N/m)
    axial_damping: float = 0.05  #: damping of one face spring (N s/m)
    diagonal_damping: float = 0.05  #: damping of one diagonal spring (N s/m)
    min_spacing: float = 0.5  #: hard compression stop, fraction of the rest spacing
    max_spacing: float = 1.15  #: hard tension stop, fraction of the rest spacing

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, check_int, "n_rungs", low=2)
        check_fields(
            self, check_real, "axial_stiffness", "diagonal_stiffness", "axial_damping", "diagonal_damping", low=0.0
        )
        check_fields(self, check_real, "min_spacing", "max_spacing", **_POSITIVE)
        if not self.min_spacing < 1.0 < self.max_spacing:
            raise ValueError(
                "LinearSponge.min_spacing < 1 < LinearSponge.max_spacing is required, got "
                f"min_spacing={self.min_spacing}, max_spacing={self.max_spacing}"
            )
        if self.grasp_span > self.width:
            raise ValueError(f"LinearSponge.grasp_span must be <= width = {self.width}, got {self.grasp_span}")

    @property
    def spacing(self) -> float:
        """Rest distance between neighbouring rungs, ``a = length / (n_rungs - 1)`` (m)."""
        return self.length / (self.n_rungs - 1)

    @property
    def rung_mass(self) -> float:
        """Mass of one rung (kg)."""
        return self.mass / self.n_rungs

    @property
    def rung_moment(self) -> float:
        """Moment of one rung, two node masses at its faces: ``m (width/2)^2`` (kg m^2)."""
        return self.rung_mass * (self.width / 2.0) ** 2

    @property
    def bend_stiffness(self) -> float:
        """Equivalent rotary stiffness of one rung joint, ``2 k_axial (width/2)^2`` (N m/rad)."""
        return 2.0 * self.axial_stiffness * (self.width / 2.0) ** 2

    def stability_nodes(self) -> tuple[StabilityNode, ...]:
        """Each rung with its axial and diagonal springs (levers: ``h/2`` and ``(h/2) a / |d|``)."""
        a, h = self.spacing, self.width
        diag = math.hypot(a, h)
        k_ax, k_dg = self.axial_stiffness, self.diagonal_stiffness
        # one neighbour: two face springs and two diagonals
        k_lin_per_neighbour = 2.0 * k_ax + 2.0 * k_dg
        k_rot_per_neighbour = 2.0 * k_ax * (h / 2.0) ** 2 + 2.0 * k_dg * (h / 2.0 * a / diag) ** 2
        nodes = []
        for i in range(self.n_rungs):
            neighbours = (i > 0) + (i < self.n_rungs - 1)
            nodes.append(
                StabilityNode(
                    f"rung {i}",
                    self.rung_mass,
                    self.rung_moment,
                    neighbours * k_lin_per_neighbour,
                    neighbours * k_rot_per_neighbour,
                )
            )
        return tuple(nodes)


#: Preset class per object name, in the paper's order.
PRESETS: dict[str, type[ObjectPreset]] = {
    cls.name: cls for cls in (ElasticCable, LinearSponge, PlasticFolder, NHBeam, ArticulatedWallet, RigidBox)
}


def make_preset(name: str, **overrides: Any) -> ObjectPreset:
    """The preset ``name`` with fields ``overrides`` changed.

    Raises:
        TypeError: ``name`` is not a str, or an override is not a field of the preset (the message lists
            the fields), or has the wrong type.
        ValueError: ``name`` is not one of :data:`PRESETS` (the message lists them), or an override has a
            bad value.
    """
    cls = PRESETS[check_choice(name, "name", PRESETS)]
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"{name} got unexpected field(s) {unknown}; known fields: {sorted(known)}")
    return cls(**overrides)


def stability_numbers(preset: ObjectPreset, substep_dt: float) -> list[tuple[str, str, float]]:
    """``(body, "linear" | "rotary", c)`` for every body, ``c = dt sqrt(2 k / m)`` resp. ``(2 kappa / I)``.

    Raises:
        TypeError: ``substep_dt`` is not a real number.
        ValueError: ``substep_dt`` is not finite and > 0.
    """
    substep_dt = check_real(substep_dt, "substep_dt", **_POSITIVE)
    out = []
    for node in preset.stability_nodes():
        out.append((node.label, "linear", substep_dt * math.sqrt(2.0 * node.k_linear / node.mass)))
        out.append((node.label, "rotary", substep_dt * math.sqrt(2.0 * node.k_rotary / node.moment)))
    return out


def check_stability(preset: ObjectPreset, substep_dt: float) -> float:
    """Reject a preset whose springs are too stiff for ``substep_dt`` (s); return the largest c.

    Raises:
        TypeError: ``substep_dt`` is not a real number.
        ValueError: ``substep_dt`` is not finite and > 0, or (naming the body and its ``c``) some ``c > 1``
            (see the module docstring).
    """
    substep_dt = check_real(substep_dt, "substep_dt", **_POSITIVE)
    numbers = stability_numbers(preset, substep_dt)
    label, kind, c = max(numbers, key=lambda item: item[2])
    if c > 1.0:
        raise ValueError(
            f"{type(preset).__name__} is unstable at substep_dt={substep_dt:.6g} s: stability number "
            f"c = {c:.3g} > 1 at {label} ({kind} springs; c = dt*sqrt(2 k_node / m_node), with the moment "
            "of inertia for rotary springs). Soften the springs, make the bodies heavier/wider, or use a "
            "smaller substep."
        )
    return c
