"""`ToolDesign`: one point ξ = (depth_scale, width_scale, spikes) of the design space (SPEC §1)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology import space

if TYPE_CHECKING:
    import trimesh

    from powder_codesign.morphology.geometry import ToolGeometry

_SCALE_DECIMALS = 6  # scales are stored to 1e-6, far below anything a printer resolves


def _format_scale(value: float) -> str:
    """Shortest decimal (at least two places) that spells a stored scale exactly."""
    for decimals in range(2, _SCALE_DECIMALS + 1):
        if abs(round(value, decimals) - value) < 1e-12:
            return f"{value:.{decimals}f}"
    return f"{value:.{_SCALE_DECIMALS}f}"


@dataclass(frozen=True)
class ToolDesign:
    """A dispensing-tool morphology.

    :param depth_scale: bowl depth relative to the standard tool, in [0.7, 1.5].
    :param width_scale: bowl width relative to the standard tool, in [0.7, 1.5].
    :param spikes: 14 rim-spike levels, each 0, 1/3, 2/3 or 1 (0.33 and 0.66 are accepted and stored
        exactly), counter-clockwise seen from above, starting at the tip.
    """

    depth_scale: float = 1.0
    width_scale: float = 1.0
    spikes: tuple[float, ...] = (0.0,) * space.N_SPIKES

    def __post_init__(self) -> None:
        depth = round(space.check_scale(self.depth_scale, "depth_scale"), _SCALE_DECIMALS)
        width = round(space.check_scale(self.width_scale, "width_scale"), _SCALE_DECIMALS)
        if isinstance(self.spikes, (str, bytes)) or not isinstance(self.spikes, Iterable):
            raise InputError(f"spikes: {self.spikes!r} is not a sequence of {space.N_SPIKES} levels")
        raw = list(self.spikes)
        if len(raw) != space.N_SPIKES:
            raise InputError(f"spikes: got {len(raw)} levels {raw!r}; exactly {space.N_SPIKES} are required")
        levels = tuple(space.snap_level(v, f"spikes[{i}]") for i, v in enumerate(raw))
        object.__setattr__(self, "depth_scale", depth)
        object.__setattr__(self, "width_scale", width)
        object.__setattr__(self, "spikes", levels)

    # ----------------------------------------------------------------------------------- identity
    @property
    def key(self) -> str:
        """Stable, short identifier, e.g. ``d1.28-w1.08-s01222011130323``.

        Scales use the fewest decimals (at least two) that spell them; each spike digit is its level in
        thirds (0–3)."""
        digits = "".join(str(round(level * 3)) for level in self.spikes)
        return f"d{_format_scale(self.depth_scale)}-w{_format_scale(self.width_scale)}-s{digits}"

    @classmethod
    def from_key(cls, key: str) -> ToolDesign:
        """Inverse of :attr:`key`."""
        try:
            d, w, s = key.split("-")
            if not (d[0] == "d" and w[0] == "w" and s[0] == "s"):
                raise ValueError
            return cls(float(d[1:]), float(w[1:]), tuple(int(ch) / 3 for ch in s[1:]))
        except (ValueError, IndexError):
            raise InputError(f"key: {key!r} is not a design key like 'd1.00-w1.00-s00000000000000'") from None

    @classmethod
    def preset(cls, name: str) -> ToolDesign:
        """A named design of the paper (see :func:`powder_codesign.morphology.presets.preset_names`)."""
        from powder_codesign.morphology.presets import get_preset

        return get_preset(name)

    # ------------------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, JSON-ready; spike levels are the exact floats 0, 1/3, 2/3, 1."""
        return {"depth_scale": self.depth_scale, "width_scale": self.width_scale, "spikes": list(self.spikes)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ToolDesign:
        """Build a design from :meth:`to_dict` output (unknown or missing fields raise ``ValueError``)."""
        if not isinstance(data, Mapping):
            raise InputError(f"design: expected a mapping, got {type(data).__name__}")
        allowed = {"depth_scale", "width_scale", "spikes"}
        unknown = set(data) - allowed
        missing = allowed - set(data)
        if unknown:
            raise InputError(f"design: unknown field(s) {sorted(unknown)}; allowed are {sorted(allowed)}")
        if missing:
            raise InputError(f"design: missing field(s) {sorted(missing)}")
        return cls(data["depth_scale"], data["width_scale"], tuple(data["spikes"]))

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> ToolDesign:
        return cls.from_dict(json.loads(text))

    @classmethod
    def from_configuration(cls, config: Mapping[str, Any]) -> ToolDesign:
        """From a ConfigSpace configuration of :func:`~powder_codesign.morphology.space.configuration_space`."""
        return cls(
            config[space.DEPTH_PARAM],
            config[space.WIDTH_PARAM],
            tuple(config[space.spike_param(i)] for i in range(space.N_SPIKES)),
        )

    def to_configuration_values(self) -> dict[str, float]:
        """Values for ``ConfigSpace.Configuration(space, values=...)``."""
        values = {space.DEPTH_PARAM: self.depth_scale, space.WIDTH_PARAM: self.width_scale}
        values.update({space.spike_param(i): level for i, level in enumerate(self.spikes)})
        return values

    # ---------------------------------------------------------------------------------- geometry
    @property
    def semi_axes(self) -> tuple[float, float, float]:
        """Semi-axes (a, b, c) of the inner bowl ellipsoid in mm."""
        return (
            space.STANDARD_LENGTH / 2,
            space.STANDARD_WIDTH * self.width_scale / 2,
            space.STANDARD_DEPTH * self.depth_scale,
        )

    @property
    def width_mm(self) -> float:
        return space.STANDARD_WIDTH * self.width_scale

    @property
    def depth_mm(self) -> float:
        return space.STANDARD_DEPTH * self.depth_scale

    def spike_heights(self) -> np.ndarray:
        """Heights H_k = level_k × H_max (1.0 mm) × depth_scale, in mm (14 values)."""
        return np.asarray(self.spikes) * space.SPIKE_MAX_HEIGHT * self.depth_scale

    @cached_property
    def geometry(self) -> ToolGeometry:
        """Derived geometry: rim arcs, spike runs and the numba collider parameters."""
        from powder_codesign.morphology.geometry import ToolGeometry

        return ToolGeometry(self)

    def volume(self) -> float:
        """Morphological volume V of SPEC §1.1 in mm³: half-ellipsoid plus the spike-bounded cylinder."""
        a, b, c = self.semi_axes
        return (2.0 / 3.0) * np.pi * a * b * c + np.pi * a * b * float(self.spike_heights().min())

    def capacity(self) -> float:
        """Powder capacity in mm³: the bowl's inner volume plus the rim cylinder walled by the spikes.

        The walled region above the rim is π·a·b times the spikes' mean height weighted by arc fraction,
        i.e. the bowl's effective depth grows with how much of the rim is walled and how high.
        """
        a, b, c = self.semi_axes
        walled = float(np.dot(space.ARC_FRACTIONS, self.spike_heights()))
        return (2.0 / 3.0) * np.pi * a * b * c + np.pi * a * b * walled

    def sdf(self, points: np.ndarray, include_handle: bool = True) -> np.ndarray:
        """Signed distance (mm; negative inside the material) of tool-frame points of shape (n, 3)."""
        from powder_codesign.utils import checks

        return self.geometry.sdf(checks.points(points, "points"), include_handle=include_handle)

    def mesh(self, layer_height: float | None = space.PRINT_LAYER_HEIGHT, resolution: float = 0.15) -> trimesh.Trimesh:
        """Printable triangle mesh (mm) of bowl, spikes and handle, watertight and one body.

        :param layer_height: spike heights are rounded to this layer height (mm); ``None`` keeps them
            exact, so that the mesh is the same solid as :meth:`sdf` describes.
        :param resolution: largest triangle edge along curved surfaces, in mm.
        """
        from powder_codesign.morphology.mesh import build_mesh

        return build_mesh(self, layer_height=layer_height, resolution=resolution)

    def to_stl(self, path: str | Path, layer_height: float | None = space.PRINT_LAYER_HEIGHT) -> Path:
        """Write the printable mesh as binary STL (atomically) and return the path."""
        from powder_codesign.utils.io import atomic_write_bytes

        data = self.mesh(layer_height=layer_height).export(file_type="stl")
        return atomic_write_bytes(Path(path), data)

    def render(self, path: str | Path, title: str | None = None) -> Path:
        """Write a PNG with a top and a side view of the printable mesh."""
        from powder_codesign.morphology.render import render_design

        return render_design(self, Path(path), title=title)

    def __str__(self) -> str:
        return self.key
