"""A block with a round blind hole for the peg-in-hole reference experiments (seed A.2 III-A).

The fixture frame sits at the hole's mouth: origin on the block's top surface at the hole
axis, z up. The hole is a cylinder of diameter ``peg_diameter + clearance`` and depth
``depth``, approximated by a ring of ``segments`` box staves (a regular polygon whose inscribed
circle is the hole), with a 45° ``chamfer`` at the mouth as manufactured holes have (another
ring of staves, tilted); four boxes around a square inscribed in the staves' outer circle
complete the top (closed everywhere outside the chamfer), and a floor closes the hole.
Sites: ``<name>_mouth`` (hole axis at the surface) and ``<name>_bottom`` (hole axis at the floor)
for grading.
"""

from __future__ import annotations

import math
from typing import Literal

import mujoco
import numpy as np
from pydantic import Field, PositiveFloat, model_validator

from tactile_skills.geometry.rotations import quat_multiply
from tactile_skills.sim.fixtures import Fixture, add_box_geom, register_fixture

_BLOCK_RGBA = (0.62, 0.64, 0.68, 1.0)


@register_fixture
class HoleBlock(Fixture):
    """A block with a blind round hole; the defaults are the seed's (Ø 3 mm peg, 20 mm deep).

    Attributes:
        peg_diameter: diameter of the peg the hole is made for (m).
        clearance: hole diameter minus peg diameter (m); the seed's fit is below 0.1 mm.
        depth: hole depth (m).
        size: block length and width (m); its height is ``depth + floor``.
        floor: thickness of the material below the hole (m).
        segments: number of staves of the polygonal hole wall.
        chamfer: radial (= axial) size of the 45° chamfer at the mouth (m); 0 for a sharp edge.
        friction: sliding friction of the block.
    """

    type: Literal["hole_block"] = "hole_block"
    peg_diameter: PositiveFloat = Field(0.003, le=0.05)
    clearance: PositiveFloat = Field(0.0001, le=0.005)
    depth: PositiveFloat = Field(0.02, le=0.1)
    size: tuple[PositiveFloat, PositiveFloat] = (0.08, 0.08)
    floor: PositiveFloat = Field(0.01, le=0.05)
    segments: int = Field(24, ge=8, le=64)
    chamfer: float = Field(0.0005, ge=0.0, le=0.005)
    friction: PositiveFloat = Field(0.3, le=2.0)

    @model_validator(mode="after")
    def _fits(self) -> HoleBlock:
        if (self.hole_radius + self.chamfer) * 8 > min(self.size):
            raise ValueError(f"size {self.size} is too small for a hole of diameter {2 * self.hole_radius} m")
        return self

    @property
    def hole_radius(self) -> float:
        return (self.peg_diameter + self.clearance) / 2

    def build(self, spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name=self.name, pos=list(self.pos), quat=self.quat)
        r = self.hole_radius
        c = self.chamfer
        wall = 2.0 * r  # radial thickness of the staves
        outer = r + c + wall
        h = self.depth
        n = self.segments
        tan = math.tan(math.pi / n) * 1.02
        # Lower staves (below the chamfer): inner face tangent to the hole circle.
        self._ring(body, "stave", n, r, outer - r, -h, -c, tan)
        if c > 0:
            # Upper staves around the chamfer, and the tilted staves that form its 45° cone.
            self._ring(body, "collar", n, r + c, outer - r - c, -c, 0.0, tan)
            slant = c * math.sqrt(2.0)
            thick = c
            for i in range(n):
                a = 2.0 * math.pi * i / n
                ca, sa = math.cos(a), math.sin(a)
                # Face midpoint (r + c/2, -c/2); centre pushed half a thickness into the material.
                radial = r + c / 2 + thick / (2 * math.sqrt(2.0))
                z = -c / 2 - thick / (2 * math.sqrt(2.0))
                geom = add_box_geom(body, f"{self.name}_chamfer{i}", (thick, 2 * (r + c) * tan, slant),
                                    (radial * ca, radial * sa, z), _BLOCK_RGBA, self.friction)
                # Rotate about z by a, then tilt the box 45° about its tangential axis.
                qz = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
                qt = (math.cos(math.pi / 8), 0.0, math.sin(math.pi / 8), 0.0)
                geom.quat = list(quat_multiply(np.array(qz), np.array(qt)))
        lx, ly = self.size
        # The four boxes leave a square of half-side ``cut`` open; its corners lie on the circle the
        # staves' outer faces circumscribe, so the top is closed everywhere outside the chamfer.
        cut = outer / math.sqrt(2.0)
        side_w = ly / 2 - cut
        end_l = lx / 2 - cut
        z_mid = -h / 2
        add_box_geom(body, f"{self.name}_north", (lx, side_w, h), (0, cut + side_w / 2, z_mid), _BLOCK_RGBA,
                     self.friction)
        add_box_geom(body, f"{self.name}_south", (lx, side_w, h), (0, -cut - side_w / 2, z_mid), _BLOCK_RGBA,
                     self.friction)
        add_box_geom(body, f"{self.name}_east", (end_l, 2 * cut, h), (cut + end_l / 2, 0, z_mid), _BLOCK_RGBA,
                     self.friction)
        add_box_geom(body, f"{self.name}_west", (end_l, 2 * cut, h), (-cut - end_l / 2, 0, z_mid), _BLOCK_RGBA,
                     self.friction)
        add_box_geom(body, f"{self.name}_floor", (lx, ly, self.floor), (0, 0, -h - self.floor / 2), _BLOCK_RGBA,
                     self.friction)
        body.add_site(name=f"{self.name}_mouth", pos=[0.0, 0.0, 0.0], size=[0.001, 0, 0])
        body.add_site(name=f"{self.name}_bottom", pos=[0.0, 0.0, -h], size=[0.001, 0, 0])

    def _ring(self, body: mujoco.MjsBody, label: str, n: int, inner: float, thickness: float, z_low: float,
              z_high: float, tan: float) -> None:
        """``n`` box staves whose inner faces are tangent to the circle of radius ``inner``."""
        height = z_high - z_low
        outer = inner + thickness
        for i in range(n):
            a = 2.0 * math.pi * i / n
            center = ((inner + thickness / 2) * math.cos(a), (inner + thickness / 2) * math.sin(a),
                      (z_low + z_high) / 2)
            geom = add_box_geom(body, f"{self.name}_{label}{i}", (thickness, 2.0 * outer * tan, height), center,
                                _BLOCK_RGBA, self.friction)
            geom.quat = [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
