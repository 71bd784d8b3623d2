"""A cell file's robot files: where its URDF, SRDF and mesh packages are, and the URDF read
into Pinocchio models.

``robot.urdf`` and ``robot.srdf`` are found, in this order, as an absolute path, as a path
relative to the cell file's folder (the working directory for a spec built in code), then,
for the shipped cells and older files, inside example-robot-data's ``robots/`` folder.
``robot.package_dirs`` (absolute or relative to the cell file) are where ``package://`` mesh
names resolve, before example-robot-data's own folder.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from lvibra.cell.spec import CellSpec
from lvibra.errors import CellSpecError, RobotModelError

ERD_RELATIVE = Path("share") / "example-robot-data" / "robots"

CONTINUOUS_RANGE = (-2 * math.pi, 2 * math.pi)
"""The range [rad] a continuous joint is given: two turns, as xArm7's URDF bounds its
endless-looking joints, so the angle stays one number IK, Ruckig and the sweeps bound."""


def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data.

    The PyPI wheel installs it under ``<site-packages>/cmeel.prefix/share/example-robot-data``
    and ships no Python loader, so it is looked up on ``sys.path``.
    """
    candidates = [Path(p) / "cmeel.prefix" / ERD_RELATIVE for p in sys.path if p]
    candidates += [Path(sys.prefix) / ERD_RELATIVE, Path("/opt/openrobots") / ERD_RELATIVE]
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    raise RobotModelError(
        "example-robot-data is not installed (no share/example-robot-data/robots on sys.path); "
        "install it with: pip install example-robot-data"
    )


def cell_folder(spec: CellSpec) -> Path:
    """The folder relative robot paths start from: the cell file's, or the working directory
    for a spec built in code."""
    return Path(spec.source).parent if spec.source else Path.cwd()


def robot_file(spec: CellSpec, key: str) -> Path:
    """The file ``robot.<key>`` (``"urdf"`` or ``"srdf"``) names; CellSpecError listing every
    place tried when none holds it."""
    value = getattr(spec.robot, key)
    given = Path(value)
    tried = [(given, "absolute")] if given.is_absolute() else [
        (cell_folder(spec) / given, "beside the cell file"),
        (example_robot_data_dir() / given, "in example-robot-data"),
    ]
    for path, _ in tried:
        try:
            if path.is_file():
                return path
        except (OSError, ValueError):  # a name too long, a NUL byte: not this place
            continue
    places = "; ".join(f"{path} ({where})" for path, where in tried)
    raise CellSpecError(
        f"robot.{key} = {value!r} is not a file: tried {places}; give an absolute path, a path "
        "relative to the cell file's folder or one inside example-robot-data's robots/ folder, "
        "e.g. 'panda_description/urdf/panda_collision.urdf'",
        field=f"robot.{key}",
        source=spec.source or None,
    )


def package_dirs(spec: CellSpec) -> list[Path]:
    """Where ``package://`` names resolve: ``robot.package_dirs`` (each checked to be a
    folder), then the folder two levels above example-robot-data's ``robots/``."""
    dirs = []
    for k, value in enumerate(spec.robot.package_dirs):
        path = Path(value) if Path(value).is_absolute() else cell_folder(spec) / value
        if not path.is_dir():
            kind = "is not a folder" if path.exists() else "does not exist"
            raise CellSpecError(
                f"robot.package_dirs[{k}] = {value!r}: {path} {kind}; give folders (absolute or "
                "relative to the cell file's folder) that hold the packages package:// names start "
                "with",
                field=f"robot.package_dirs[{k}]",
                source=spec.source or None,
            )
        dirs.append(path)
    return [*dirs, example_robot_data_dir().parent.parent]


def load_urdf(spec: CellSpec, urdf: Path, dirs: list[Path],
              kind: pin.GeometryType = pin.GeometryType.COLLISION) -> tuple[pin.Model, pin.GeometryModel]:
    """The kinematic model of ``urdf`` and its collision (or ``kind``) geometry, its continuous
    joints read as revolute ones over :data:`CONTINUOUS_RANGE`; CellSpecError naming
    ``robot.urdf`` when Pinocchio cannot read it."""
    packages = [str(d) for d in dirs]
    try:
        xml = _continuous_as_revolute(urdf)
        if xml is None:
            return pin.buildModelsFromUrdf(
                str(urdf), package_dirs=packages, geometry_types=kind
            )
        model = pin.buildModelFromXML(xml)
        return model, pin.buildGeomFromUrdfString(model, xml, kind, package_dirs=packages)
    except (RuntimeError, ValueError, ET.ParseError) as exc:
        reason = " ".join(str(exc).split())[:300]
        hint = ("; a package:// mesh is found in the folders of robot.package_dirs (each holding the "
                "package's folder), then in example-robot-data's") if "mesh" in reason.lower() else ""
        raise CellSpecError(
            f"robot.urdf = {spec.robot.urdf!r}: Pinocchio cannot load {urdf}: {reason}{hint}",
            field="robot.urdf",
            source=spec.source or None,
        ) from None


def _continuous_as_revolute(urdf: Path) -> str | None:
    """The URDF's text with every continuous joint made revolute over
    :data:`CONTINUOUS_RANGE` (its velocity and effort kept), and relative mesh names made
    absolute (a text has no folder); None when it has no continuous joint."""
    root = ET.parse(urdf).getroot()
    continuous = [j for j in root.findall("joint") if j.get("type") == "continuous"]
    if not continuous:
        return None
    lo, hi = CONTINUOUS_RANGE
    for joint in continuous:
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(lo))
        limit.set("upper", repr(hi))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str(urdf.parent / name))
    return ET.tostring(root, encoding="unicode")
