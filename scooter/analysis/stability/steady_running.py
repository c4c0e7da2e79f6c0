"""What "steady straight running" means for each model (book section 9.1).

The reference motion of a linearisation and the coordinate partitioning that
goes with it: which coordinates are dependent, which speeds independent, which
coordinates sit at static equilibrium, which states are ignorable, and how the
kept coordinates group into the lateral and in-plane motions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SteadyRunning", "MODEL_NAMES", "STEADY_RUNNING", "get_model"]


@dataclass(frozen=True)
class SteadyRunning:
    """The reference motion and the coordinate partitioning of a model (book section 9.1).

    Names are coordinate names; a speed is named ``<coordinate>_d``.

    * ``dependent`` -- coordinates solved from ``C(q) = 0``, with ``guess``.
    * ``speeds`` -- the independent speeds ``u``; ``forward`` is the one equal
      to ``v`` at the reference (the others are zero there).
    * ``equilibrium`` -- independent coordinates found from static equilibrium
      (their accelerations zero); the other independent coordinates are zero.
    * ``ignorable`` -- states dropped after the check that nothing depends on them.
    * ``groups`` -- ``(namer, coordinates)``: which kept coordinates form the
      lateral and the in-plane motions, named by :func:`name_lateral` and
      :func:`name_in_plane`.
    * ``heave, pitch, length`` -- the base body's height and pitch coordinates
      and a length (m) to compare heave with pitch when naming in-plane modes.
    * ``branch`` -- coordinates whose cosine must be +1 (outer side of a tyre).
    """

    coordinates: tuple
    dependent: tuple
    guess: tuple
    speeds: tuple
    forward: str
    equilibrium: tuple
    ignorable: tuple
    groups: tuple
    heave: str = ""
    pitch: str = ""
    length: float = 1.0
    branch: tuple = ()

    @property
    def independent(self):
        return tuple(c for c in self.coordinates if c not in self.dependent)


def _scooter_running(params):
    from ...models.model import COORDINATES
    return SteadyRunning(
        coordinates=COORDINATES,
        dependent=("z2", "theta2", "phi82", "theta82", "xi5", "xi7", "eta5", "eta7"),
        guess=(params["zB"] + 1.0, 0.0, 0.0, 0.0, math.pi / 2, math.pi / 2, 2 * math.pi,
               2 * math.pi),
        speeds=("x2", "phi2", "delta", "theta62", "s43"),
        forward="x2",
        equilibrium=("theta62", "s43"),
        ignorable=("x2", "y2", "psi2", "theta76", "theta54", "x2_d"),
        groups=(("lateral", ("phi2", "delta")), ("in-plane", ("theta62", "s43"))),
        heave="z2", pitch="theta2", length=params["w"] / 2, branch=("eta5", "eta7"))


def _bicycle_running(params):
    from ...models.bicycle import BICYCLE_COORDINATES
    return SteadyRunning(
        coordinates=BICYCLE_COORDINATES,
        dependent=("z", "theta", "xiR", "xiF"),
        guess=(params["rR"], 0.0, math.pi / 2, math.pi / 2),
        speeds=("x", "phi", "delta"),
        forward="x",
        equilibrium=(),
        ignorable=("x", "y", "psi", "thetaR", "thetaF", "x_d"),
        groups=(("lateral", ("phi", "delta")),))


MODEL_NAMES = ("scooter", "benchmark-bicycle")
STEADY_RUNNING = {"scooter": _scooter_running, "benchmark-bicycle": _bicycle_running}


def get_model(name, progress=False):
    """The derived model ``name`` (one of :data:`MODEL_NAMES`), cached per process by
    :func:`scooter.models.catalog.get_model`."""
    if name not in STEADY_RUNNING:
        raise ValueError(f"unknown model {name!r}; choose one of: {', '.join(MODEL_NAMES)}")
    from ...models.catalog import get_model as catalog_model
    return catalog_model(name, progress=progress)


def _parameters(name, params):
    """``(values dict, vector)`` of the model's parameters with the given changes."""
    if name == "scooter":
        from ...models.parameters import Parameters
        if isinstance(params, Parameters):
            P = params
        else:
            P = Parameters(**(params or {}))
        return P.as_dict(), P.vector()
    from ...models.bicycle import bicycle_parameter_vector, bicycle_parameters
    values = bicycle_parameters(**(params or {}))
    return values, bicycle_parameter_vector(values)
