"""Whether a model has usable dynamics, and an estimate for one that has none.

:func:`dynamics_problems` names every joint whose joint-space inertia vanishes at the
neutral configuration, telling apart a joint that moves **no mass** (no link after it has
an ``<inertial>`` with mass) from one that moves **mass but no inertia** about its axis
(a point mass on the axis, zero inertia tensors). Forward dynamics would divide by zero
for either, so the model is refused with all of them, and the missing limits, in one
message (:func:`check_dynamics`).

:func:`estimate_inertia` is the opt-in way out for a URDF that carries kinematics only
(``--inertia-from-geometry DENSITY``): each link without mass gets the mass, centre of
mass and inertia of its collision geometry (the visual geometry where it has none) as a
solid of uniform density. coal computes the volume, centre and inertia of every shape and
closed mesh (``computeVolume``, ``computeCOM``, ``computeMomentofInertiaRelatedToCOM``);
real links are hollow and carry motors, so the estimate is a guess that the result says
it is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, MissingLimit, URDFError, option


class SingularDynamics(URDFError):
    """Joints that move no mass or no inertia (and any missing limits), in one message."""


ZERO = 1e-12  # [-] relative size of a diagonal entry of M(q) that counts as zero


def _child_link(model: pin.Model, joint: int) -> str | None:
    bodies = [f.name for f in model.frames if f.parentJoint == joint and f.type == pin.BODY]
    return bodies[0] if bodies else None


def dynamics_problems(model: pin.Model) -> list[str]:
    """One phrase per 1-DOF joint whose joint-space inertia vanishes at the neutral
    configuration, in joint order ("moves no mass" or "moves mass but no inertia")."""
    data = model.createData()
    with np.errstate(all="ignore"):
        M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    if not np.all(np.isfinite(M)):
        return []  # reported by the caller's finiteness check
    diag = np.diag(M)
    scale = max(1.0, float(np.max(np.abs(diag)))) if diag.size else 1.0
    out = []
    for j in range(1, model.njoints):
        if model.joints[j].nv != 1:
            continue
        k = model.idx_vs[j]
        if diag[k] > ZERO * scale:
            continue
        subtree = list(model.subtrees[j])
        mass = sum(model.inertias[i].mass for i in subtree)
        link = _child_link(model, j)
        where = f" (link '{link}' and the links after it)" if link else ""
        if mass > 0.0:
            out.append(f"joint '{model.names[j]}' moves {mass:g} kg but no inertia about its "
                       f"axis{where}: the mass sits on the axis with zero inertia tensors")
        else:
            out.append(f"joint '{model.names[j]}' moves no mass{where}")
    return out


def check_dynamics(model: pin.Model, source: str, missing: MissingLimit | None = None) -> None:
    """Refuse a model with a singular M(q) or missing limits, naming every problem at once.

    Raises:
        MissingLimit: limits are missing and the dynamics are fine (its own message).
        URDFError: some joint moves no mass or no inertia (with the missing limits, if
            any, in the same message).
    """
    problems = dynamics_problems(model)
    if not problems:
        if missing is not None:
            raise missing
        return
    massless = all(model.inertias[j].mass == 0.0 for j in range(1, model.njoints))
    head = (
        "no link has mass (the URDF carries kinematics only); "
        if massless and len(problems) > 1 else ""
    )
    fix = (
        "give those links an <inertial> with positive mass and inertia, estimate them from "
        f"the geometry with {option('inertia_from_geometry', 'DENSITY')} [kg/m^3], or lock "
        "the joints"
    )
    message = f"{head}{'; '.join(problems)}: the dynamics are singular; {fix}"
    if missing is not None:
        message += f"; and {missing.args[0]}"
    raise SingularDynamics(source, message)


def _solid(geometry, density: float) -> pin.Inertia | None:
    """The inertia of one coal shape or closed mesh as a uniform solid, in its own frame."""
    try:
        volume = float(geometry.computeVolume())
        com = np.asarray(geometry.computeCOM(), dtype=float).reshape(3)
        inertia = np.asarray(geometry.computeMomentofInertiaRelatedToCOM(), dtype=float)
    except (RuntimeError, AttributeError, ValueError):
        return None
    if not (np.isfinite(volume) and volume > 0 and np.all(np.isfinite(inertia))):
        return None
    return pin.Inertia(density * volume, com, density * inertia.reshape(3, 3))


def estimate_inertia(
    model: pin.Model, xml: str, package_dirs: Sequence[str], density: float
) -> list[str]:
    """Give every joint that carries no mass the solid inertia of its geometry.

    Args:
        model: the full model, changed in place (before any joint is locked).
        xml: the URDF text.
        package_dirs: folders for ``package://`` meshes.
        density: uniform density [kg/m^3].

    Returns:
        The names of the links whose mass and inertia were estimated.

    Raises:
        ConfigError: the density is not a positive number, or the URDF has no geometry
            to estimate from.
    """
    if not (np.isfinite(density) and density > 0):
        raise ConfigError(f"{option('inertia_from_geometry')} {density!r} must be a positive "
                          "density [kg/m^3] (aluminium 2700, plastic 1200)")
    estimated: dict[int, pin.Inertia] = {}
    for kind in (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL):
        try:
            geoms = pin.buildGeomFromUrdfString(model, xml, kind, package_dirs=list(package_dirs))
        except (ValueError, RuntimeError):
            continue
        for obj in geoms.geometryObjects:
            j = obj.parentJoint
            if j == 0 or j in estimated and kind == pin.GeometryType.VISUAL:
                continue
            if model.inertias[j].mass > 0.0:
                continue
            solid = _solid(obj.geometry, density)
            if solid is None:
                continue
            part = obj.placement.act(solid)
            estimated[j] = estimated[j] + part if j in estimated else part
    if not estimated:
        raise ConfigError(
            f"{option('inertia_from_geometry')}: the URDF has no collision or visual "
            "geometry whose volume can be computed for its massless links"
        )
    names = []
    for j, inertia in sorted(estimated.items()):
        model.inertias[j] = inertia
        names.append(_child_link(model, j) or model.names[j])
    return names


def check_inertia(model: pin.Model, source: str, missing: MissingLimit | None = None) -> None:
    """Refuse a model whose joint-space inertia M(q) is singular at the neutral
    configuration (a joint that moves no mass, such as a zero-mass last link): ABA would
    divide by zero and every run would diverge. Every joint that moves no mass or no
    inertia, and every missing limit, is named in one message."""
    g = np.asarray(model.gravity.linear, dtype=float)
    if not (np.all(np.isfinite(g)) and np.linalg.norm(g) <= 1e3):
        raise ConfigError(
            f"the model's gravity {g.tolist()} [m/s^2] is not a finite, plausible vector; "
            "set model.gravity (Earth's: [0, 0, -9.81])"
        )
    data = model.createData()
    with np.errstate(all="ignore"):
        M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    if not np.all(np.isfinite(M)):
        raise URDFError(
            source,
            "the joint-space inertia matrix is not finite at the neutral configuration: a "
            "mass, inertia or offset is NaN, infinite or too large; fix the links' "
            "<inertial> and the joints' <origin>",
        )
    diag = np.diag(M)
    scale = max(1.0, float(np.max(np.abs(diag)))) if diag.size else 1.0
    check_dynamics(model, source, missing)
    if diag.size and not np.linalg.eigvalsh(M)[0] > 1e-12 * scale:
        raise URDFError(
            source,
            "the joint-space inertia matrix is singular at the neutral configuration; give "
            "every moving link positive mass and inertia",
        )
