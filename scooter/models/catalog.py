"""The models the package builds, by name, and how each starts running (book chapter 10).

``get_model(name)`` returns the derived model (with its
:class:`~scooter.toolkit.system.ModelData`); ``running_state(name, backend, speed,
roll, roll_rate)`` a consistent state of it moving forward at ``speed`` with a
lean ``roll``: what ``python -m scooter simulate --model NAME`` starts from.
"""
from __future__ import annotations

__all__ = ["MODEL_NAMES", "get_model", "running_state"]

MODEL_NAMES = ("scooter", "benchmark-bicycle", "rolling-disc")
_MODELS: dict = {}


def get_model(name, progress=False):
    """The derived model ``name`` (one of :data:`MODEL_NAMES`), once per process."""
    if name not in MODEL_NAMES:
        raise ValueError(f"unknown model {name!r}; choose one of: {', '.join(MODEL_NAMES)}")
    if name not in _MODELS:
        if name == "scooter":
            from .model import scooter_model
            _MODELS[name] = scooter_model(progress=progress)
        elif name == "benchmark-bicycle":
            from .bicycle import bicycle_model
            _MODELS[name] = bicycle_model(progress=progress)
        else:
            from .disc import rolling_disc_model
            _MODELS[name] = rolling_disc_model(progress=progress)
    return _MODELS[name]


def running_state(name, backend, speed=5.0, roll=0.0, roll_rate=0.0):
    """``(q0, qd0)``: model ``name`` running straight at ``speed`` (m/s), leaning ``roll`` (rad).

    Scooter: :func:`~scooter.models.initial.scooter_initial_state` (``roll`` must be 0:
    its roll follows from the rider). Bicycle:
    :func:`~scooter.models.bicycle.bicycle_initial_state`.
    Rolling disc: lean ``phi = roll``, spin rate ``speed / R``.
    """
    import numpy as np
    if name == "scooter":
        from .parameters import Parameters
        from .initial import scooter_initial_state
        if roll != 0.0:
            raise ValueError("roll: the scooter starts upright (use --roll-rate), got "
                             f"{roll!r}")
        return scooter_initial_state(backend, Parameters(), speed, np.zeros(8),
                                     roll_rate=roll_rate)
    if name == "benchmark-bicycle":
        from .bicycle import bicycle_initial_state
        return bicycle_initial_state(backend, speed=speed, roll=roll, roll_rate=roll_rate)
    from .disc import disc_parameter_vector
    from .initial import model_initial_state
    p = disc_parameter_vector()
    return model_initial_state(backend, p, coordinates={"phi": roll},
                               speeds={"theta": speed / p[1], "phi": roll_rate})
