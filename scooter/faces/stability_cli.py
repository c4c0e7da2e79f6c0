"""``python -m scooter stability``: eigenvalues versus speed from the command line (book chapter 9).

A subcommand of :mod:`scooter.faces.cli` (``add_arguments(parser)`` and
``run(args)``): the linearisation of :mod:`scooter.analysis.stability` at each
speed, its critical speeds printed, the result saved to ``.npz`` and, with
``--plot``, drawn by :mod:`scooter.faces.stability_plots`.
"""
from __future__ import annotations

from ..analysis.stability import MODEL_NAMES, eigenvalues_vs_speed, parse_speeds

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    """Options of ``python -m scooter stability``."""
    parser.add_argument("--model", default="scooter", choices=MODEL_NAMES,
                        help="the scooter or the Whipple benchmark bicycle")
    parser.add_argument("--speeds", default="0:15:61",
                        help="START:STOP:N or V1,V2,... in m/s (default 0:15:61)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change a physical parameter (SI units)")
    parser.add_argument("--output", required=True, help="write the result to FILE.npz")
    parser.add_argument("--plot", default=None,
                        help="write eigenvalues versus speed and the root locus (PNG, PDF or SVG)")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")


def run(args) -> int:
    """Run the ``stability`` command: eigenvalues, critical speeds, ``.npz`` and plot."""
    from ..toolkit.errors import UsageError, check_outputs
    from ..models.parameters import parse_set
    check_outputs(output=(args.output, (".npz",)), plot=(args.plot, (".png", ".pdf", ".svg")))
    speeds = parse_speeds(args.speeds)
    if args.model == "scooter":
        changes = parse_set(args.set)
    else:
        changes = {}
        for item in args.set:
            if "=" not in item:
                raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
            name, value = item.split("=", 1)
            try:
                changes[name.strip()] = float(value)
            except ValueError:
                raise UsageError(f"--set {name}: {value!r} is not a number") from None
    try:
        result = eigenvalues_vs_speed(args.model, speeds, changes, progress=not args.quiet)
    except (ValueError, RuntimeError) as exc:  # e.g. no upright equilibrium (--set k4=0)
        raise UsageError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
    print(result.summary())
    result.save_npz(args.output)
    print(f"wrote {args.output}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .stability_plots import default_ylim, plot_eigenvalues, plot_root_locus
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
        plot_eigenvalues(result, axes[0], ylim=default_ylim(result))
        plot_root_locus(result, axes[1])
        fig.tight_layout()
        from ..toolkit.atomic import atomic_path
        with atomic_path(args.plot) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        print(f"wrote {args.plot}")
    return 0
