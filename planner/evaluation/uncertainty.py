"""What the user says the real robot may be: the uncertainty of a robust plan, and its
samples (docs/robustness.md).

:class:`Uncertainty` holds the stated ranges: a payload at the tool frame, relative errors
on the link masses, centres of mass and rotational inertias, joint friction (the URDF's
``<dynamics damping friction>`` or given values, each a value or a range), a
torque-command delay and measurement noise. :meth:`Uncertainty.draw` turns it into
:class:`~planner.sim.plant.Plant` samples: the corners of the payload and mass ranges
(every link's mass at the same end of its range), then ``samples`` points of a seeded
Latin hypercube or Sobol sequence (:mod:`scipy.stats.qmc`) over every range, each link
and joint drawn on its own.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.exceptions import ConfigError
from planner.model.robot import RobotModel
from planner.sim.plant import Plant, perturbed_model

SAMPLERS = ("lhs", "sobol")


@dataclass(frozen=True)
class Range:
    """A closed interval [lo, hi] (lo == hi: one value)."""

    lo: float
    hi: float

    @property
    def fixed(self) -> bool:
        return self.lo == self.hi

    def at(self, u: float) -> float:
        """The value at fraction ``u`` in [0, 1] of the interval."""
        return self.lo if self.fixed else self.lo + float(u) * (self.hi - self.lo)

    def to_list(self) -> list[float]:
        return [self.lo, self.hi]

    def __str__(self) -> str:
        return f"{self.lo:g}" if self.fixed else f"{self.lo:g}..{self.hi:g}"


def parse_range(value: Any, name: str, unit: str = "", minimum: float = 0.0) -> Range:
    """A :class:`Range` from a number, ``"A..B"`` (or ``"A"``) or a list [A, B].

    Raises:
        ConfigError: not a number or a range of numbers, not finite, below ``minimum``
            or A > B.
    """
    flag = "--" + name.replace("_", "-")
    form = f"{flag} {value!r}: expected a number or a range LO..HI{f' [{unit}]' if unit else ''}"
    if isinstance(value, bool):
        raise ConfigError(form)
    if isinstance(value, (int, float)):
        parts = [value]
    elif isinstance(value, str):
        parts = value.split("..")
    elif isinstance(value, (list, tuple)) and len(value) in (1, 2):
        parts = list(value)
    else:
        raise ConfigError(form)
    try:
        nums = [float(p) for p in parts]
    except (TypeError, ValueError):
        raise ConfigError(form) from None
    if len(nums) not in (1, 2) or not all(math.isfinite(x) for x in nums):
        raise ConfigError(form)
    lo, hi = nums[0], nums[-1]
    if lo > hi:
        raise ConfigError(f"{flag} {value!r}: the low end {lo:g} is above the high end {hi:g}")
    if lo < minimum:
        raise ConfigError(f"{flag} {value!r}: must be >= {minimum:g}{f' {unit}' if unit else ''}")
    return Range(lo, hi)


def _vector3(value: Any, name: str, nonnegative: bool = False) -> np.ndarray:
    flag = "--" + name.replace("_", "-")
    if isinstance(value, str):
        value = value.replace(",", " ").split()
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{flag} {value!r}: expected three numbers") from None
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise ConfigError(f"{flag}: expected three finite numbers, got {v.size}")
    if nonnegative and np.any(v < 0):
        raise ConfigError(f"{flag}: the principal moments must be >= 0 kg m^2")
    return v


def _relative(value: Any, name: str) -> float:
    flag = "--" + name.replace("_", "-")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{flag} {value!r}: expected a relative error, e.g. 0.1") from None
    if not (math.isfinite(x) and 0.0 <= x < 1.0):
        raise ConfigError(f"{flag} {x:g}: a relative error must be in [0, 1)")
    return x


def _fraction(value: Any) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        f = float("nan")
    if isinstance(value, bool) or not 0.0 < f <= 1.0:
        raise ConfigError(f"--robust-fraction {value!r}: the fraction of the samples that "
                          "must hold, in (0, 1], e.g. 0.9")
    return f


@dataclass(frozen=True)
class Uncertainty:
    """The stated uncertainty (module docstring); every field's zero is "none".

    Attributes:
        payload: payload mass range [kg] at the tool frame.
        payload_com: its centre of mass in the tool frame [m].
        payload_inertia: its principal moments about the centre of mass [kg·m²].
        mass_error: relative error e: each link's mass in [1 - e, 1 + e] times the URDF's.
        com_error: the same on each link's centre of mass (its offset from the joint).
        inertia_error: the same on each link's rotational inertia.
        friction: ``urdf`` (the URDF's damping and friction where no range is given) or
            ``none``.
        viscous: viscous friction range of every joint [N·m·s/rad] (None: the URDF's).
        coulomb: Coulomb friction range of every joint [N·m] (None: the URDF's).
        delay: torque-command delay [controller ticks].
        noise_q: measurement noise on q, standard deviation [rad or m].
        noise_v: measurement noise on q̇, standard deviation [rad/s or m/s].
        samples: sampled points besides the corners.
        sampler: ``lhs`` (Latin hypercube) or ``sobol``.
        seed: seed of the samples and of the noise.
        fraction: the fraction of the samples a robust plan must hold, in (0, 1] (1: every
            one; below 1, the chance-constrained reading).
    """

    payload: Range = Range(0.0, 0.0)
    payload_com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    payload_inertia: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mass_error: float = 0.0
    com_error: float = 0.0
    inertia_error: float = 0.0
    friction: str = "urdf"
    viscous: Range | None = None
    coulomb: Range | None = None
    delay: int = 0
    noise_q: float = 0.0
    noise_v: float = 0.0
    samples: int = 16
    sampler: str = "lhs"
    seed: int = 1
    fraction: float = 1.0

    @classmethod
    def from_spec(cls, spec: dict, seed: int = 1) -> Uncertainty:
        """From the ``robust.*`` keys of a specification (each checked; one-line errors)."""
        def get(key):
            return spec.get(f"robust.{key}")

        kw: dict[str, Any] = {"seed": int(seed)}
        if get("payload") is not None:
            kw["payload"] = parse_range(get("payload"), "payload", "kg")
        if get("payload_com") is not None:
            kw["payload_com"] = _vector3(get("payload_com"), "payload_com")
        if get("payload_inertia") is not None:
            kw["payload_inertia"] = _vector3(get("payload_inertia"), "payload_inertia", True)
        for key in ("mass_error", "com_error", "inertia_error"):
            if get(key) is not None:
                kw[key] = _relative(get(key), key)
        if get("friction") is not None:
            if get("friction") not in ("urdf", "none"):
                raise ConfigError(f"--friction {get('friction')!r}: choose urdf or none")
            kw["friction"] = get("friction")
        if get("viscous") is not None:
            kw["viscous"] = parse_range(get("viscous"), "viscous", "N m s/rad")
        if get("coulomb") is not None:
            kw["coulomb"] = parse_range(get("coulomb"), "coulomb", "N m")
        if get("delay") is not None:
            d = get("delay")
            if isinstance(d, bool) or not float(d).is_integer() or d < 0 or d > 1000:
                raise ConfigError(f"--delay {d!r}: a whole number of controller ticks, 0 to 1000")
            kw["delay"] = int(d)
        for key in ("noise_q", "noise_v"):
            if get(key) is not None:
                x = float(get(key))
                if not (math.isfinite(x) and x >= 0):
                    raise ConfigError(f"--{key.replace('_', '-')} {x:g}: must be >= 0 and finite")
                kw[key] = x
        if get("samples") is not None:
            n = get("samples")
            if isinstance(n, bool) or not float(n).is_integer() or not 0 <= n <= 4096:
                raise ConfigError(f"--samples {n!r}: a whole number from 0 to 4096")
            kw["samples"] = int(n)
        if get("sampler") is not None:
            if get("sampler") not in SAMPLERS:
                raise ConfigError(f"--sampler {get('sampler')!r}: choose lhs or sobol")
            kw["sampler"] = get("sampler")
        if get("fraction") is not None:
            kw["fraction"] = _fraction(get("fraction"))
        return cls(**kw)

    def stated(self, robot: RobotModel | None = None) -> bool:
        """True when anything is uncertain (with ``robot``: also its URDF friction)."""
        some = (self.payload.hi > 0 or self.mass_error or self.com_error or self.inertia_error
                or self.delay or self.noise_q or self.noise_v
                or (self.viscous is not None and self.viscous.hi > 0)
                or (self.coulomb is not None and self.coulomb.hi > 0))
        return bool(some)

    def friction_ranges(self, robot: RobotModel) -> tuple[list[Range], list[Range]]:
        """Viscous and Coulomb ranges per DOF: the given ones, else the URDF's values."""
        nv = robot.nv
        urdf = self.friction == "urdf"
        damping = np.asarray(robot.model.damping, dtype=float) if urdf else np.zeros(nv)
        fric = np.asarray(robot.model.friction, dtype=float) if urdf else np.zeros(nv)
        vis = [self.viscous or Range(float(damping[i]), float(damping[i])) for i in range(nv)]
        cou = [self.coulomb or Range(float(fric[i]), float(fric[i])) for i in range(nv)]
        return vis, cou

    def dimensions(self, robot: RobotModel) -> list[tuple[str, Range]]:
        """The sampled coordinates, each (name, range): only the ranges that vary."""
        nj = robot.model.njoints - 1
        names = [robot.model.names[j] for j in range(1, nj + 1)]
        dims = [("payload", self.payload)]
        for what, e in (("mass", self.mass_error), ("com", self.com_error),
                        ("inertia", self.inertia_error)):
            dims += [(f"{what}:{n}", Range(1 - e, 1 + e)) for n in names]
        vis, cou = self.friction_ranges(robot)
        dims += [(f"viscous:{n}", r) for n, r in zip(robot.dof_names, vis, strict=True)]
        dims += [(f"coulomb:{n}", r) for n, r in zip(robot.dof_names, cou, strict=True)]
        return [(n, r) for n, r in dims if not r.fixed]

    def nominal_values(self, robot: RobotModel) -> dict[str, float]:
        """Every coordinate at its nominal value (ranges of friction at their middle)."""
        nj = robot.model.njoints - 1
        names = [robot.model.names[j] for j in range(1, nj + 1)]
        out = {"payload": self.payload.lo}
        for what in ("mass", "com", "inertia"):
            out.update({f"{what}:{n}": 1.0 for n in names})
        vis, cou = self.friction_ranges(robot)
        out.update({f"viscous:{n}": r.at(0.5) for n, r in zip(robot.dof_names, vis, strict=True)})
        out.update({f"coulomb:{n}": r.at(0.5) for n, r in zip(robot.dof_names, cou, strict=True)})
        return out

    def points(self, robot: RobotModel) -> list[tuple[str, dict[str, float]]]:
        """(label, coordinates) of every sample: the corners, then the sampled points."""
        dims = dict(self.dimensions(robot))
        base = self.nominal_values(robot)
        out = []
        corner_axes = []
        if "payload" in dims:
            corner_axes.append([("payload", dims["payload"].lo), ("payload", dims["payload"].hi)])
        mass = [n for n in dims if n.startswith("mass:")]
        if mass:
            e = self.mass_error
            corner_axes.append([(tuple(mass), 1 - e), (tuple(mass), 1 + e)])
        for i, combo in enumerate(itertools.product(*corner_axes) if corner_axes else ()):
            values = dict(base)
            for key, x in combo:
                for k in key if isinstance(key, tuple) else (key,):
                    values[k] = x
            out.append((f"corner {i + 1}", values))
        n = self.samples
        names = list(dims)
        if n and names:
            from scipy.stats import qmc

            engine = (qmc.LatinHypercube(d=len(names), seed=self.seed) if self.sampler == "lhs"
                      else qmc.Sobol(d=len(names), scramble=True, seed=self.seed))
            U = engine.random(n)
            for i in range(n):
                values = dict(base)
                values.update({k: dims[k].at(U[i, j]) for j, k in enumerate(names)})
                out.append((f"{self.sampler} {i + 1}", values))
        elif n and (self.noise_q or self.noise_v):  # only the noise varies: its seeds
            out += [(f"noise {i + 1}", dict(base)) for i in range(n)]
        if not out:  # nothing varies: the one perturbed plant (delay, fixed values)
            out.append(("fixed", dict(base)))
        return out

    def plant(self, robot: RobotModel, values: dict[str, float], index: int,
              label: str = "") -> Plant:
        """The :class:`Plant` of one sample's coordinates."""
        nj = robot.model.njoints - 1
        names = [robot.model.names[j] for j in range(1, nj + 1)]
        scale = {w: np.array([values[f"{w}:{n}"] for n in names])
                 for w in ("mass", "com", "inertia")}
        model = perturbed_model(robot.model, robot.frame_id, values["payload"], self.payload_com,
                                self.payload_inertia, scale["mass"], scale["com"],
                                scale["inertia"])
        return Plant(
            model,
            np.array([values[f"viscous:{n}"] for n in robot.dof_names]),
            np.array([values[f"coulomb:{n}"] for n in robot.dof_names]),
            self.delay, self.noise_q, self.noise_v,
            seed=int(np.random.SeedSequence([self.seed, index]).generate_state(1)[0]),
            label=label, nominal_model=model is robot.model,
        )

    def draw(self, robot: RobotModel) -> list[Sample]:
        """Every sample of this uncertainty for ``robot``."""
        return [Sample(i, label, values, self.plant(robot, values, i, label))
                for i, (label, values) in enumerate(self.points(robot))]

    def to_dict(self) -> dict[str, Any]:
        """The stated uncertainty as plain data (the JSON's ``robust.uncertainty``)."""
        return {
            "payload_kg": self.payload.to_list(),
            "payload_com_m": self.payload_com.tolist(),
            "payload_inertia_kgm2": self.payload_inertia.tolist(),
            "mass_error": self.mass_error,
            "com_error": self.com_error,
            "inertia_error": self.inertia_error,
            "friction": self.friction,
            "viscous": None if self.viscous is None else self.viscous.to_list(),
            "coulomb": None if self.coulomb is None else self.coulomb.to_list(),
            "delay_ticks": self.delay,
            "noise_q": self.noise_q,
            "noise_v": self.noise_v,
            "samples": self.samples,
            "sampler": self.sampler,
            "seed": self.seed,
            "fraction": self.fraction,
        }

    def describe(self) -> str:
        """One line: what is uncertain."""
        parts = []
        if self.payload.hi > 0:
            parts.append(f"payload {self.payload} kg")
        for key in ("mass_error", "com_error", "inertia_error"):
            if getattr(self, key):
                parts.append(f"{key.replace('_', ' ')} ±{100 * getattr(self, key):g} %")
        if self.viscous is not None:
            parts.append(f"viscous {self.viscous} N m s/rad")
        if self.coulomb is not None:
            parts.append(f"Coulomb {self.coulomb} N m")
        if self.delay:
            parts.append(f"delay {self.delay} ticks")
        if self.noise_q or self.noise_v:
            parts.append(f"noise q {self.noise_q:g}, q̇ {self.noise_v:g}")
        return ", ".join(parts) or "none"


@dataclass(frozen=True)
class Sample:
    """One sample: its index, label, coordinates and plant."""

    index: int
    label: str
    values: dict[str, float]
    plant: Plant

    def changed(self, nominal: dict[str, float]) -> dict[str, float]:
        """The coordinates that differ from ``nominal``."""
        return {k: v for k, v in self.values.items() if nominal.get(k) != v}


def sample_labels(samples: Sequence[Sample]) -> list[str]:
    return [s.label for s in samples]
