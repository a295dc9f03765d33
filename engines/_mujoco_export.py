"""A vehicle as a self-contained MuJoCo model: MJCF with the ``combistab.tyres`` plugin, and its library.

:func:`export_mujoco` writes ``<out>/<vehicle name>.xml`` and ``<out>/combistab_tyres.so``. The
MJCF is the ``mujoco`` engine's own model (the same bodies, joints, plugin instance and drive
actuator; :func:`~._mujoco.vehicle_mjcf`) at one speed, with keyframe 0 holding the initial
state, and boxes to look at (no mass, no contact: the dynamics are the engine's). Plain MuJoCo
then reproduces ``combistab simulate --engine mujoco``::

    mujoco.mj_loadPluginLibrary("<out>/combistab_tyres.so")
    model = mujoco.MjModel.from_xml_path("<out>/<vehicle name>.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_step(model, data)  # 0.01 s per step, the tyre and drive forces inside

With ``steer`` (a :class:`~combistab.scenarios.SteerInput`) the model carries its table and the
plugin turns the steered wheels by delta(d->time) (time 0 at the keyframe), as the engine's
lateral runs do.

The library links the ``libmujoco`` of the wheel it was built with (by its soname, so any
installation of the same MuJoCo version serves).
"""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

from combistab.scenarios import SteerInput, lumped_wheels

from ._mujoco import MujocoEngine, vehicle_mjcf

LIBRARY_NAME = "combistab_tyres.so"
"""The exported plugin library's file name."""

BOX_HALF_WIDTH_M, BOX_HALF_HEIGHT_M = 1.25, 0.5
"""Half the width and height of the boxes drawn for the units [m] (display only)."""


@dataclass(frozen=True)
class ExportedModel:
    """The written files: the MJCF ``xml`` and the plugin ``library``."""

    xml: Path
    library: Path


def model_file_name(vehicle) -> str:
    """``<vehicle name>.xml``, with anything but letters, digits, '-', '_' and '.' as '_'."""
    return re.sub(r"[^\w.-]", "_", vehicle.name) + ".xml"


def _add_display_geoms(root: ElementTree.Element, vehicle) -> None:
    """A massless, contact-free box per unit (from its front-most to its rear-most point: axles,
    hitches, mass centre; the towing unit's 1 m past its front axle) and a wheel per lumped
    wheel, a light and a chequered road, so that MuJoCo's viewer shows the vehicle."""
    asset = ElementTree.Element("asset")
    ElementTree.SubElement(
        asset,
        "texture",
        name="road",
        type="2d",
        builtin="checker",
        rgb1="0.35 0.35 0.35",
        rgb2="0.45 0.45 0.45",
        width="256",
        height="256",
    )
    ElementTree.SubElement(asset, "material", name="road", texture="road", texrepeat="1 1", texuniform="true")
    root.insert(list(root).index(root.find("worldbody")), asset)
    visual = ElementTree.Element("visual")
    ElementTree.SubElement(visual, "global", offwidth="1280", offheight="800")
    root.insert(list(root).index(asset), visual)
    world = root.find("worldbody")
    ElementTree.SubElement(world, "light", name="sun", pos="0 0 50", dir="0 0 -1", directional="true")
    ElementTree.SubElement(
        world, "geom", name="road", type="plane", size="0 0 1", material="road", contype="0", conaffinity="0"
    )
    wheels = lumped_wheels(vehicle)
    for body in root.iter("body"):
        unit = next(u for u in vehicle.units if u.name == body.get("name"))
        index = vehicle.units.index(unit)
        points = [0.0, unit.cm_x_m, *(a.x_m for a in unit.axles)]
        points += [] if unit.rear_hitch_x_m is None else [unit.rear_hitch_x_m]
        front, rear = max(points) + (1.0 if index == 0 else 0.0), min(points)
        half_length = max(0.5 * (front - rear), 0.5)
        centre = 0.5 * (front + rear)
        ElementTree.SubElement(
            body,
            "geom",
            type="box",
            size=f"{half_length!r} {BOX_HALF_WIDTH_M!r} {BOX_HALF_HEIGHT_M!r}",
            pos=f"{centre!r} 0 {BOX_HALF_HEIGHT_M + 0.5!r}",
            density="0",
            contype="0",
            conaffinity="0",
            rgba="0.3 0.5 0.8 0.6" if index == 0 else "0.8 0.6 0.3 0.6",
        )
        for wheel in (w for w in wheels if w.unit_index == index):
            ElementTree.SubElement(
                body,
                "geom",
                type="cylinder",
                size="0.5 0.15",
                pos=f"{wheel.x_m!r} {wheel.y_m!r} 0.5",
                euler="90 0 0",
                density="0",
                contype="0",
                conaffinity="0",
                rgba="0.1 0.1 0.1 1",
            )


def export_mujoco(
    vehicle, speed_mps: float, initial_state, out_dir: str | Path, *, step_s: float = 0.01, steer=None
) -> ExportedModel:
    """Write the vehicle at ``speed_mps`` from the common ``initial_state`` (n_states,) into ``out_dir``.

    ``step_s``: the model's RK4 step [s] (the engine's default). The speed is the plugin
    instance's ``speed`` attribute; keyframe 0 (``start``) has x = y = psi = 0 and the state's
    articulation angles, lateral velocity and rates. ``steer``: a
    :class:`~combistab.scenarios.SteerInput` the model is driven by (None: straight ahead).
    """
    engine = MujocoEngine(vehicle, step_s=step_s)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if steer is not None:  # checked as the engine's lateral runs check it
        steer = SteerInput.from_knots(steer.name, steer.step_s, steer.angles_rad, steer.rates_rad_per_s)
    text = vehicle_mjcf(
        vehicle,
        step_s=engine.step_s,
        plugin=engine.plugin_attributes(speed_mps, steer=steer is not None),
        keyframe=engine.initial_qpos_qvel(speed_mps, initial_state),
        steer=steer,
    )
    root = ElementTree.fromstring(text)
    _add_display_geoms(root, vehicle)
    ElementTree.indent(root)
    xml = out / model_file_name(vehicle)
    xml.write_text(ElementTree.tostring(root, encoding="unicode") + "\n")
    library = out / LIBRARY_NAME
    shutil.copyfile(engine.plugin_library, library)
    return ExportedModel(xml=xml, library=library)
