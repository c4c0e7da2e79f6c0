"""Command line: ``python -m scooter COMMAND ...`` (the stable interface for scripts).

Commands
--------
``simulate SCENARIO``  run one of the five scenarios, print a summary, optionally save ``.npz``
``simulate --model M`` run another model (``benchmark-bicycle``, ``rolling-disc``) from
                       ``--speed`` and ``--roll``
``cache clear|info``   empty or describe the on-disk cache
``bench``              benchmark the backends (module :mod:`scooter.faces.bench`)
``animate SCENARIO``   write a 3-D animation (module :mod:`scooter.faces.animation`)
``stability``          eigenvalues versus speed (module :mod:`scooter.faces.stability_cli`)
``control``            closed-loop eigenvalues versus speed (module :mod:`scooter.analysis.control`)
``layers``             which module imports which, by layer (module :mod:`scooter.faces.layers`)

Exit status: 0 on success (a detected fall is a success), 2 with a one-line
message on bad input, 1 when an output cannot be written, 130 on Ctrl-C
(every output is written atomically, so an interrupted run leaves none half-written).
"""
from __future__ import annotations

import argparse
import importlib
import math
import sys

from ..toolkit.atomic import atomic_path
from ..toolkit.errors import UsageError, check_outputs
from ..models.parameters import parse_set

__all__ = ["main", "add_simulation_arguments", "simulation_kwargs", "parse_set"]

# Subcommands implemented in their own modules: name -> (module, one-line help).
# A module provides ``add_arguments(parser)`` and ``run(args) -> int``.
PLUGINS = {
    "bench": ("scooter.faces.bench", "benchmark the registered backends"),
    "animate": ("scooter.faces.animation", "animate a scenario to HTML, GIF or MP4"),
    "stability": ("scooter.faces.stability_cli", "linearised eigenvalues versus speed"),
    "control": ("scooter.analysis.control",
                "steer-torque control: closed-loop eigenvalues vs speed"),
    "layers": ("scooter.faces.layers", "the package's import graph, layer by layer, from the code"),
}


def _checked_backend(name):
    """The backend ``name`` (the default when None), refused unless it is registered."""
    from ..backends import DEFAULT_BACKEND, available_backends
    backend = name or DEFAULT_BACKEND
    if backend not in available_backends():
        raise UsageError(f"unknown backend {backend!r}; available backends: "
                         f"{', '.join(available_backends())}")
    return backend


def add_simulation_arguments(parser, scenario=True):
    """The options shared by ``simulate`` and ``animate``."""
    from ..models.scenarios import scenario_names
    if scenario:
        parser.add_argument("scenario", help="one of: " + ", ".join(scenario_names()))
    parser.add_argument("--backend", default=None, help="backend name (see --list-backends)")
    parser.add_argument("--t-end", type=float, default=None, help="duration, s")
    parser.add_argument("--speed", type=float, default=None, help="initial speed v, m/s")
    parser.add_argument("--torque-slope", type=float, default=None,
                        help="K in tau = +K t (motor) or -K t (brake), N m/s")
    parser.add_argument("--amplitude", type=float, default=None, help="rider amplitude A, rad")
    parser.add_argument("--omega", type=float, default=None, help="rider frequency w, rad/s")
    parser.add_argument("--alpha", type=float, default=50.0, help="Baumgarte alpha, 1/s")
    parser.add_argument("--beta", type=float, default=50.0, help="Baumgarte beta, 1/s")
    parser.add_argument("--rtol", type=float, default=None, help="relative tolerance")
    parser.add_argument("--atol", type=float, default=None, help="absolute tolerance")
    parser.add_argument("--liftoff-tolerance", type=float, default=None, metavar="N",
                        help="tension a wheel contact may carry before the run stops, N "
                             "(default 1%% of the weight; 'inf' keeps the contact bilateral "
                             "as in the thesis)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change a physical parameter (names of the book's parameter table)")
    parser.add_argument("--integrator", default="auto", metavar="NAME",
                        help="auto (the backend's compiled Dormand-Prince, else scipy RK45), "
                             "a scipy explicit method RK45, DOP853, RK23, or an implicit one "
                             "for stiff cases: Radau, BDF")
    parser.add_argument("--max-steps", type=int, default=None, metavar="N",
                        help=f"step budget of the run (default {_default('DEFAULT_MAX_STEPS')})")
    parser.add_argument("--min-step", type=float, default=None, metavar="SECONDS",
                        help=f"shortest step allowed, s (default {_default('DEFAULT_MIN_STEP')})")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    # the rider's steer-torque controller (book chapter 11)
    parser.add_argument("--controller", default=None, choices=["none", "lqr", "roll-rate"],
                        help="steer-torque controller (default: lqr for lane-change and turn, "
                             "none otherwise)")
    parser.add_argument("--gain", type=float, default=None,
                        help="roll-rate gain k in T_delta = k phidot, N m s/rad")
    parser.add_argument("--torque-limit", type=float, default=None, metavar="N",
                        help="steer-torque limit, N m (default 10)")
    parser.add_argument("--offset", type=float, default=None, metavar="M",
                        help="lane-change lateral offset, m (default 1)")
    parser.add_argument("--radius", type=float, default=None, metavar="M",
                        help="turn radius, m (default 10; negative: to the right)")
    parser.add_argument("--roll-rate", type=float, default=None, metavar="W",
                        help="initial deck roll rate, rad/s")


def _control_kwargs(args):
    """The controller options of ``simulate``, checked (book chapter 11)."""
    for name in ("gain", "torque_limit", "offset", "radius", "roll_rate"):
        value = getattr(args, name, None)
        if value is not None and not math.isfinite(value):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    if args.torque_limit is not None and not args.torque_limit > 0:
        raise UsageError(f"--torque-limit must be > 0 N m, got {args.torque_limit}")
    scenario = getattr(args, "scenario", None)
    if args.offset is not None and scenario != "lane-change":
        raise UsageError("--offset applies to the lane-change scenario only")
    if args.radius is not None and scenario != "turn":
        raise UsageError("--radius applies to the turn scenario only")
    if args.gain is not None and args.controller != "roll-rate":
        raise UsageError("--gain is the roll-rate gain: use it with --controller roll-rate")
    if args.torque_limit is not None and args.controller in (None, "none") and \
            scenario not in ("lane-change", "turn"):
        raise UsageError("--torque-limit needs --controller lqr or roll-rate")
    return dict(controller=args.controller, gain=args.gain, torque_limit=args.torque_limit,
                offset=args.offset, radius=args.radius, roll_rate=args.roll_rate)


def _default(name):
    return getattr(importlib.import_module("scooter.analysis.simulate"), name)


def simulation_kwargs(args):
    """Keyword arguments of :func:`scooter.analysis.simulate.simulate` from parsed options."""
    from ..models.parameters import Parameters
    from ..models.scenarios import scenario_names
    from ..analysis.simulate import (DEFAULT_ATOL, DEFAULT_MAX_STEPS, DEFAULT_MIN_STEP,
                                     DEFAULT_RTOL, METHODS)
    if getattr(args, "scenario", None) is not None and args.scenario not in scenario_names():
        raise UsageError(f"unknown scenario {args.scenario!r}; choose one of: "
                         f"{', '.join(scenario_names())}")
    backend = _checked_backend(args.backend)
    for name in ("t_end", "speed", "torque_slope", "amplitude", "omega", "alpha", "beta", "rtol",
                 "atol"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):  # (--liftoff-tolerance may be inf)
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    try:
        params = Parameters(**parse_set(args.set))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    choice = getattr(args, "integrator", "auto")
    if choice != "auto" and choice not in METHODS:
        raise UsageError(f"unknown integrator {choice!r}; choose one of: auto, "
                         f"{', '.join(METHODS)}")
    integrator = dict(method="RK45", integrator="auto") if choice == "auto" else dict(
        method=choice, integrator="scipy")
    max_steps = getattr(args, "max_steps", None)
    min_step = getattr(args, "min_step", None)
    if max_steps is not None and max_steps < 1:
        raise UsageError(f"--max-steps must be at least 1, got {max_steps}")
    if min_step is not None and not (math.isfinite(min_step) and min_step > 0):
        raise UsageError(f"--min-step must be a finite number > 0, got {min_step}")
    integrator["max_steps"] = DEFAULT_MAX_STEPS if max_steps is None else max_steps
    integrator["min_step"] = DEFAULT_MIN_STEP if min_step is None else min_step
    return dict(**integrator, scenario=args.scenario, backend=backend, params=params,
                t_end=args.t_end,
                speed=args.speed, torque_slope=args.torque_slope, amplitude=args.amplitude,
                omega=args.omega, alpha=args.alpha, beta=args.beta,
                rtol=args.rtol if args.rtol is not None else DEFAULT_RTOL,
                atol=args.atol if args.atol is not None else DEFAULT_ATOL,
                liftoff_tolerance=args.liftoff_tolerance, progress=not args.quiet,
                **_control_kwargs(args))


_SCOOTER_ONLY = ("torque_slope", "amplitude", "omega", "controller", "gain", "torque_limit",
                 "offset", "radius")


def _cmd_simulate_model(args):
    """``simulate --model NAME``: any model of :mod:`~scooter.models.catalog`, from running."""
    from ..backends import get_backend
    from ..models.catalog import MODEL_NAMES, get_model, running_state
    from ..analysis.simulate import DEFAULT_ATOL, DEFAULT_RTOL, METHODS, simulate_model
    if args.model not in MODEL_NAMES:
        raise UsageError(f"unknown model {args.model!r}; choose one of: {', '.join(MODEL_NAMES)}")
    if args.scenario is not None:
        raise UsageError(f"a scenario ({args.scenario!r}) is for the scooter; --model "
                         f"{args.model} runs from --speed and --roll")
    for name in _SCOOTER_ONLY + ("set",):
        if getattr(args, name, None) not in (None, []):
            raise UsageError(f"--{name.replace('_', '-')} applies to the scooter's scenarios "
                             f"only, not to --model {args.model}")
    backend = _checked_backend(args.backend)
    for name in ("t_end", "speed", "roll", "roll_rate", "alpha", "beta", "rtol", "atol"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    speed = 5.0 if args.speed is None else args.speed
    roll = 0.0 if args.roll is None else args.roll
    t_end = 5.0 if args.t_end is None else args.t_end
    if not 0 <= speed <= 50:
        raise UsageError(f"--speed must be in [0, 50] m/s, got {speed}")
    if not abs(roll) < math.pi / 4:
        raise UsageError(f"--roll must be in (-pi/4, pi/4) rad, got {roll}")
    if not 0 < t_end <= 1000:
        raise UsageError(f"--t-end must be in (0, 1000] s, got {t_end}")
    choice = getattr(args, "integrator", "auto")
    if choice != "auto" and choice not in METHODS:
        raise UsageError(f"unknown integrator {choice!r}; choose one of: auto, "
                         f"{', '.join(METHODS)}")
    check_outputs(output=(args.output, (".npz",)))
    if args.plot:
        raise UsageError(f"--plot draws the scooter's summary figure; not for --model {args.model}")
    model = get_model(args.model, progress=not args.quiet)
    be = get_backend(backend, model, progress=not args.quiet)
    q0, qd0 = running_state(args.model, be, speed=speed, roll=roll,
                            roll_rate=args.roll_rate or 0.0)
    extra = {k: v for k, v in (("max_steps", args.max_steps), ("min_step", args.min_step),
                               ("liftoff_tolerance", args.liftoff_tolerance)) if v is not None}
    result = simulate_model(
        model, (q0, qd0), t_end, backend=backend, alpha=args.alpha, beta=args.beta,
        rtol=args.rtol if args.rtol is not None else DEFAULT_RTOL,
        atol=args.atol if args.atol is not None else DEFAULT_ATOL,
        method="RK45" if choice == "auto" else choice,
        integrator="auto" if choice == "auto" else "scipy", progress=not args.quiet, **extra)
    result.meta["settings"] = {"speed": speed, "roll": roll, "roll_rate": args.roll_rate or 0.0}
    print(result.summary())
    if args.output:
        result.save_npz(args.output)
        print(f"wrote {args.output}")
    return 0


def _cmd_simulate(args):
    from ..analysis.simulate import simulate
    if getattr(args, "model", None) not in (None, "scooter"):
        return _cmd_simulate_model(args)
    if args.scenario is None:
        raise UsageError("simulate needs a SCENARIO (or --model NAME)")
    if getattr(args, "roll", None) not in (None, 0.0):
        raise UsageError("--roll is for --model benchmark-bicycle or rolling-disc; the scooter "
                         "starts upright (use --roll-rate)")
    kwargs = simulation_kwargs(args)
    check_outputs(output=(args.output, (".npz",)), plot=(args.plot, (".png", ".pdf", ".svg")))
    try:
        result = simulate(**kwargs)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(result.summary())
    if args.output:
        result.save_npz(args.output)
        print(f"wrote {args.output}")
    if args.plot:
        from .plotting import summary_figure
        fig = summary_figure(result)
        with atomic_path(args.plot) as tmp:
            fig.savefig(tmp, dpi=120)
        print(f"wrote {args.plot}")
    return 0


def _cmd_cache(args):
    from ..toolkit import cache
    if args.action == "clear":
        try:
            report = cache.clear(force=args.force)
        except cache.NotACacheError as exc:
            raise UsageError(str(exc)) from None
        print("\n".join(report.lines()))
        return 1 if report.failed else 0
    root = cache.cache_dir()
    if not root.is_dir():
        raise UsageError(f"the cache path {root} is not a folder")
    files = [f for e in root.iterdir() if cache.is_own_entry(e)
             for f in ([e] if e.is_file() else e.rglob("*")) if f.is_file()]
    size = sum(f.stat().st_size for f in files)
    print(f"{root}: {len(files)} files, {size / 1e6:.1f} MB")
    return 0


def _cmd_backends(args):
    from ..backends import DEFAULT_BACKEND, available_backends
    for name in available_backends():
        print(name + (" (default)" if name == DEFAULT_BACKEND else ""))
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _build_parser(plugin=None):
    parser = _Parser(prog="python -m scooter", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("simulate", help="run a scenario (or another model) and print a summary")
    add_simulation_arguments(p, scenario=False)
    from ..models.scenarios import scenario_names
    p.add_argument("scenario", nargs="?", default=None,
                   help="one of: " + ", ".join(scenario_names()) + " (the scooter)")
    p.add_argument("--model", default=None,
                   help="scooter (default), benchmark-bicycle or rolling-disc")
    p.add_argument("--roll", type=float, default=None, metavar="RAD",
                   help="initial roll (lean) of --model benchmark-bicycle or rolling-disc, rad")
    p.add_argument("--output", default=None, help="write the result to FILE.npz")
    p.add_argument("--plot", default=None, help="write the scenario's summary figure (PNG)")
    p.set_defaults(func=_cmd_simulate)
    p = sub.add_parser("cache", help="manage the on-disk cache")
    p.add_argument("action", choices=["clear", "info"])
    p.add_argument("--force", action="store_true",
                   help="clear a folder without the scooter marker (only scooter's entries go)")
    p.set_defaults(func=_cmd_cache)
    p = sub.add_parser("backends", help="list the registered backends")
    p.set_defaults(func=_cmd_backends)
    for name, (module, text) in PLUGINS.items():
        p = sub.add_parser(name, help=text)
        if name == plugin:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(func=mod.run)
    return parser


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    plugin = argv[0] if argv and argv[0] in PLUGINS else None
    try:
        if plugin is not None:
            try:
                importlib.import_module(PLUGINS[plugin][0])
            except ImportError as exc:
                raise UsageError(f"command {plugin!r} is not available: {exc}") from None
        args = _build_parser(plugin).parse_args(argv)
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an output that could not be written (disk full, size limit)
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: one line; outputs are atomic, so none is half-written
        print("interrupted (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
