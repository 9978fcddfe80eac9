"""Heat cost allocator (HCA): a PCB snapped into a plastic casing, levered out over the wall.

The device of seed A.7 (Fig. 1–2) and seed 5.2: a casing (floor and four walls) holds a PCB
with snap-fit latches; between the PCB and one wall there is a gap where the lever goes. The
lever's tip reaches under the PCB's edge, its shaft rests on the wall's top edge (the
fulcrum), and turning it about the fulcrum lifts the PCB until the latches let go.

Object frame (the fixture frame, placed by ``pos``/``euler_deg``)
-----------------------------------------------------------------
* origin: the centre of the casing's underside (so ``pos`` z is the height it stands on);
* +x: from the gap toward the PCB (the gap is at the −x wall, the *near* wall);
* +z: up, out of the casing; +y = z × x.

With ``L, W`` the interior length and width, ``t_f`` the floor thickness, ``h`` the wall
height and ``g`` the gap: the interior is ``|x| ≤ L/2, |y| ≤ W/2``, its floor at ``z = t_f``,
the wall tops at ``z = t_f + h``; the gap is ``−L/2 ≤ x ≤ −L/2 + g``; the PCB spans
``−L/2 + g ≤ x ≤ −L/2 + g + pcb.length``, centred in y, its underside ``pcb.elevation`` above
the floor on a support block that stops ``pcb.overhang`` short of its gap-side edge (so the
lever's tip, sliding in +x along the floor, meets the support under the PCB's edge and can
lift it). The fulcrum is the near wall's inner top edge, ``x = −L/2, z = t_f + h``.

Bodies and sites (``<n>`` is the fixture name): the casing body ``<n>`` (fixed) with sites
``<n>_frame`` (object frame), ``<n>_gap`` (centre of the gap on the floor: what vision
estimates), ``<n>_fulcrum`` (middle of the fulcrum edge) and ``<n>_latch<i>`` (the hooks);
the PCB ``<n>_pcb`` (free body, frame at its centre) with site ``<n>_pcb_frame``; latch
equalities ``<n>_latch<i>``.

Latches (:mod:`tactile_skills.sim.devices.latch`) sit on the PCB's edges at mid-thickness:
``near`` (the gap side) and ``far`` take ``offset`` along y, ``left`` (+y) and ``right`` (−y)
along x, from the edge's midpoint. They open along the casing's +z.

Ground truth for grading (:class:`HcaDevice`): the PCB's pose in the object frame, how far it
moved, how far its gap-side edge rose, whether all latches let go and whether it is out.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import mujoco
import numpy as np
from pydantic import Field, PositiveFloat, ValidationInfo, field_validator

from tactile_skills.config import Config
from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.sim.devices.base import Device, DeviceFixture, harden_contacts
from tactile_skills.sim.devices.latch import Latch, add_latch
from tactile_skills.sim.fixtures import add_box_geom, register_fixture
from tactile_skills.sim.tools import LeverBladeTool

#: Thickness of the lever blade the experiments use (m): the narrowest gap that takes it.
LEVER_BLADE_THICKNESS: float = LeverBladeTool.model_fields["thickness"].default
_CASING_RGBA = (0.92, 0.92, 0.88, 1.0)
_SUPPORT_RGBA = (0.8, 0.8, 0.76, 1.0)
_PCB_RGBA = (0.1, 0.45, 0.2, 1.0)


class Casing(Config):
    """The plastic casing. Lengths in metres; ``length``/``width`` are interior dimensions."""

    length: PositiveFloat = Field(0.100, le=0.5, description="interior length along x (m)")
    width: PositiveFloat = Field(0.040, le=0.5, description="interior width along y (m)")
    wall_height: PositiveFloat = Field(0.015, le=0.1, description="wall top above the interior floor (m)")
    wall_thickness: PositiveFloat = Field(0.002, le=0.02, description="(m)")
    floor_thickness: PositiveFloat = Field(0.002, le=0.02, description="(m)")
    friction: PositiveFloat = Field(0.6, le=5.0, description="sliding friction coefficient")


class Pcb(Config):
    """The printed circuit board with its components, a box."""

    length: PositiveFloat = Field(0.092, le=0.5, description="along x (m)")
    width: PositiveFloat = Field(0.036, le=0.5, description="along y (m)")
    thickness: PositiveFloat = Field(0.0016, le=0.02, description="(m)")
    mass: PositiveFloat = Field(0.025, le=1.0, description="(kg)")
    elevation: PositiveFloat = Field(0.003, le=0.05, description="underside above the casing floor (m)")
    overhang: PositiveFloat = Field(0.0025, le=0.05, description="gap-side edge beyond its support (m)")
    friction: PositiveFloat = Field(0.5, le=5.0, description="sliding friction coefficient")


class LatchPlacement(Config):
    """One snap-fit on an edge of the PCB; ``strength``/``wear`` override the device's."""

    edge: Literal["near", "far", "left", "right"]
    offset: float = Field(0.0, description="from the edge's midpoint along the edge (m)")
    strength: PositiveFloat | None = Field(None, le=1000.0, description="release load of the new latch (N)")
    wear: float | None = Field(None, ge=0.0, le=1.0)


def _default_latches() -> tuple[LatchPlacement, ...]:
    return tuple(LatchPlacement(edge=e, offset=o) for e in ("left", "right") for o in (-0.03, 0.03))


@register_fixture
class Hca(DeviceFixture):
    """A heat cost allocator; geometry and frames in the module docstring.

    Defaults are the nominal HCA of type ``hca_a`` (``data/devices/hca_a.yaml``): a 100 × 40 mm
    interior, 15 mm walls, a 92 × 36 mm PCB 3 mm above the floor, a 5 mm gap and four 22 N
    latches on the long edges.
    """

    TOLERANCED: ClassVar[tuple[str, ...]] = (
        "casing.length", "casing.width", "casing.wall_height", "pcb.length", "pcb.width", "gap",
    )

    type: Literal["hca"] = "hca"
    device_type: str = Field("hca", pattern=r"^[a-z][a-z0-9_]*$")
    latch_strength: PositiveFloat = Field(22.0, le=1000.0, description="release load of a new latch (N)")
    casing: Casing = Casing()
    pcb: Pcb = Field(Pcb(), validate_default=True)
    gap: PositiveFloat = Field(0.005, validate_default=True, description="gap between the near wall and the PCB (m)")
    latches: tuple[LatchPlacement, ...] = Field(_default_latches(), min_length=1, validate_default=True)

    @field_validator("pcb")
    @classmethod
    def _pcb_fits(cls, pcb: Pcb, info: ValidationInfo) -> Pcb:
        casing = info.data.get("casing")
        if casing is None:
            return pcb
        if pcb.width > casing.width:
            raise ValueError(f"pcb.width {pcb.width} m is wider than the casing interior "
                             f"(casing.width {casing.width} m)")
        if pcb.elevation + pcb.thickness >= casing.wall_height:
            raise ValueError(f"the PCB's top ({pcb.elevation + pcb.thickness:.4g} m above the floor) must stay below "
                             f"the wall top (casing.wall_height {casing.wall_height} m): the fulcrum is the wall edge")
        if pcb.overhang >= pcb.length:
            raise ValueError(f"pcb.overhang {pcb.overhang} m must be shorter than pcb.length {pcb.length} m")
        return pcb

    @field_validator("gap")
    @classmethod
    def _gap_fits(cls, gap: float, info: ValidationInfo) -> float:
        if gap < LEVER_BLADE_THICKNESS:
            raise ValueError(f"gap {gap} m is narrower than the {LEVER_BLADE_THICKNESS} m lever blade")
        casing, pcb = info.data.get("casing"), info.data.get("pcb")
        if casing is not None and pcb is not None and gap + pcb.length > casing.length + 1e-12:
            raise ValueError(f"gap {gap} m + pcb.length {pcb.length} m exceed the interior length "
                             f"(casing.length {casing.length} m)")
        return gap

    @field_validator("latches")
    @classmethod
    def _latches_on_edges(cls, latches: tuple[LatchPlacement, ...], info: ValidationInfo) -> tuple[LatchPlacement, ...]:
        pcb = info.data.get("pcb")
        if pcb is None:
            return latches
        for i, latch in enumerate(latches):
            half = pcb.width / 2 if latch.edge in ("near", "far") else pcb.length / 2
            if abs(latch.offset) > half:
                raise ValueError(f"latches.{i}.offset {latch.offset} m is off the PCB's {latch.edge} edge "
                                 f"(|offset| ≤ {half:.4g} m)")
        return latches

    # -- geometry in the object frame -------------------------------------------------------

    @property
    def floor_top(self) -> float:
        """z of the interior floor (m)."""
        return self.casing.floor_thickness

    @property
    def wall_top(self) -> float:
        """z of the wall tops, the fulcrum's height (m)."""
        return self.casing.floor_thickness + self.casing.wall_height

    @property
    def pcb_top(self) -> float:
        """z of the PCB's top at rest (m)."""
        return self.floor_top + self.pcb.elevation + self.pcb.thickness

    @property
    def pcb_centre(self) -> tuple[float, float, float]:
        """Rest position of the PCB's centre (m)."""
        p = self.pcb
        x = -self.casing.length / 2 + self.gap + p.length / 2
        return (x, 0.0, self.floor_top + p.elevation + p.thickness / 2)

    @property
    def gap_centre(self) -> tuple[float, float, float]:
        """Centre of the gap on the interior floor (m): the point vision estimates."""
        return (-self.casing.length / 2 + self.gap / 2, 0.0, self.floor_top)

    @property
    def fulcrum(self) -> tuple[float, float, float]:
        """Middle of the near wall's inner top edge (m)."""
        return (-self.casing.length / 2, 0.0, self.wall_top)

    def latch_anchor(self, latch: LatchPlacement) -> tuple[float, float, float]:
        """The hook's position in the PCB frame (m)."""
        p = self.pcb
        if latch.edge == "near":
            return (-p.length / 2, latch.offset, 0.0)
        if latch.edge == "far":
            return (p.length / 2, latch.offset, 0.0)
        return (latch.offset, p.width / 2 if latch.edge == "left" else -p.width / 2, 0.0)

    def latch_strengths(self) -> list[float]:
        """Release load of each latch when new (N)."""
        return [self.latch_strength if latch.strength is None else latch.strength for latch in self.latches]

    def latch_wears(self) -> list[float]:
        return [self.latch_wear if latch.wear is None else latch.wear for latch in self.latches]

    # -- building ---------------------------------------------------------------------------

    def build(self, spec: mujoco.MjSpec) -> None:
        c, p, n = self.casing, self.pcb, self.name
        L, W, t, h, f = c.length, c.width, c.wall_thickness, c.wall_height, c.floor_thickness
        body = spec.worldbody.add_body(name=n, pos=list(self.pos), quat=self.quat)
        add_box_geom(body, f"{n}_floor", (L + 2 * t, W + 2 * t, f), (0, 0, f / 2), _CASING_RGBA, c.friction)
        for side in (-1, 1):
            add_box_geom(body, f"{n}_wall_{'near' if side < 0 else 'far'}", (t, W + 2 * t, h),
                         (side * (L + t) / 2, 0, f + h / 2), _CASING_RGBA, c.friction)
            add_box_geom(body, f"{n}_wall_{'left' if side > 0 else 'right'}", (L, t, h),
                         (0, side * (W + t) / 2, f + h / 2), _CASING_RGBA, c.friction)
        centre = self.pcb_centre
        support_len = p.length - p.overhang
        add_box_geom(body, f"{n}_support", (support_len, p.width, p.elevation),
                     (centre[0] + p.overhang / 2, 0, f + p.elevation / 2), _SUPPORT_RGBA, c.friction)
        body.add_site(name=f"{n}_frame", pos=[0, 0, 0], size=[0.003, 0, 0])
        body.add_site(name=f"{n}_gap", pos=list(self.gap_centre), size=[0.0015, 0, 0], rgba=[1, 0, 0, 1])
        body.add_site(name=f"{n}_fulcrum", pos=list(self.fulcrum), size=[0.0015, 0, 0], rgba=[0, 0, 1, 1])
        pcb = spec.worldbody.add_body(name=f"{n}_pcb", pos=self.to_world(centre), quat=self.quat)
        pcb.add_freejoint(name=f"{n}_pcb_free")
        add_box_geom(pcb, f"{n}_pcb_board", (p.length, p.width, p.thickness), (0, 0, 0), _PCB_RGBA, p.friction, p.mass)
        pcb.add_site(name=f"{n}_pcb_frame", pos=[0, 0, 0], size=[0.002, 0, 0])
        harden_contacts(body, pcb)
        for i, (latch, wear) in enumerate(zip(self.latches, self.latch_wears(), strict=True)):
            anchor = self.latch_anchor(latch)
            body.add_site(name=f"{n}_latch{i}", pos=list(np.add(centre, anchor)), size=[0.0015, 0, 0],
                          rgba=[0.9, 0.6, 0.1, 1])
            add_latch(spec, f"{n}_latch{i}", f"{n}_pcb", n, anchor, wear)

    def device(self, model: mujoco.MjModel, data: mujoco.MjData) -> HcaDevice:
        latches = [Latch(model, f"{self.name}_latch{i}", s, w)
                   for i, (s, w) in enumerate(zip(self.latch_strengths(), self.latch_wears(), strict=True))]
        return HcaDevice(self, model, data, latches)


class HcaDevice(Device):
    """The runtime of an :class:`Hca`: its latches and the PCB's ground truth (object frame)."""

    fixture: Hca

    def __init__(self, fixture: Hca, model: mujoco.MjModel, data: mujoco.MjData, latches: list[Latch]) -> None:
        super().__init__(fixture, model, data, latches)
        self.pcb_body = model.body(f"{fixture.name}_pcb").id
        self._rest = np.asarray(fixture.pcb_centre)
        p = fixture.pcb
        self._corners = np.array([[sx * p.length / 2, sy * p.width / 2, sz * p.thickness / 2]
                                  for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])

    def pcb_pose(self) -> tuple[FloatArray, FloatArray]:
        """The PCB's centre (m) and orientation (w, x, y, z) in the object frame."""
        return self.body_pose(self.pcb_body)

    def pcb_displacement(self) -> float:
        """Distance of the PCB's centre from its latched rest position (m)."""
        return float(np.linalg.norm(self.pcb_pose()[0] - self._rest))

    def pcb_edge_lift(self) -> float:
        """Rise of the middle of the PCB's gap-side edge above its rest height (m)."""
        pos, quat = self.pcb_pose()
        edge = pos + matrix_from_quat(quat) @ np.array([-self.fixture.pcb.length / 2, 0.0, 0.0])
        return float(edge[2] - self._rest[2])

    def pcb_free(self) -> bool:
        """All latches have let go: the PCB is levered loose."""
        return self.all_released()

    def pcb_out(self) -> bool:
        """Whether the PCB has left the casing: all of it above the wall tops, or its centre
        outside the interior's footprint."""
        pos, quat = self.pcb_pose()
        lowest = float((pos + self._corners @ matrix_from_quat(quat).T)[:, 2].min())
        c = self.fixture.casing
        outside = abs(pos[0]) > c.length / 2 or abs(pos[1]) > c.width / 2
        return bool(lowest > self.fixture.wall_top or outside)

    def truth(self) -> dict[str, Any]:
        pos, quat = self.pcb_pose()
        return {**super().truth(), "pcb_position_obj_m": pos.tolist(), "pcb_quat_obj": quat.tolist(),
                "pcb_displacement_m": self.pcb_displacement(), "pcb_edge_lift_m": self.pcb_edge_lift(),
                "pcb_free": self.pcb_free(), "pcb_out": self.pcb_out()}
