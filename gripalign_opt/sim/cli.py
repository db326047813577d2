"""``gripalign simulate`` and ``gripalign sweep``: the physics check on the command line."""

from __future__ import annotations

import argparse
import json

from ..errors import GripAlignError

__all__ = ["add_subcommands", "COMMANDS"]


def _design_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", help="design JSON file (self-contained)")
    p.add_argument("--example", metavar="NAME", help="an embedded example design (fig12)")
    p.add_argument("--engine", choices=("pymunk", "mujoco"), default="pymunk",
                   help="physics engine (default pymunk)")
    p.add_argument("--tip-radius", type=float, default=0.5, help="tip radius, mm (default 0.5)")
    p.add_argument("--json", action="store_true", help="print JSON")


def add_subcommands(sub) -> None:
    """Register ``simulate`` and ``sweep`` on the ``gripalign`` subparsers."""
    p = sub.add_parser("simulate", help="simulate one trial of a design (physics check)")
    _design_args(p)
    p.add_argument("--offset", type=float, default=0.0, metavar="MM",
                   help="gripper height offset delta, mm (default 0)")
    p.add_argument("--mu-s", type=float, help="part-table friction (default: drawn in bounds)")
    p.add_argument("--mu-t", type=float, help="part-tip friction (default: drawn in bounds)")
    p.add_argument("--seed", type=int, default=0, help="seed of the friction draw")
    p.add_argument("--animate", metavar="OUT.gif", help="write an animation of the trial")
    p.add_argument("--yaw", type=float, metavar="DEG",
                   help="gripper yaw error, deg (Experiment 2: the 3D MuJoCo model)")

    p = sub.add_parser("sweep", help="simulate the paper's Experiment 1 (Fig. 16)")
    _design_args(p)
    p.add_argument("--trials", type=int, default=50, help="trials per offset (default 50)")
    p.add_argument("--offsets", type=float, nargs=3, metavar=("LO", "HI", "STEP"),
                   default=(-3.0, 3.0, 0.25), help="offset grid, mm (default -3 3 0.25)")
    p.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the friction draws")
    p.add_argument("-o", "--output", metavar="PLOT", help="write the Fig. 16 plot (png/pdf/svg)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--yaws", type=float, nargs=3, metavar=("LO", "HI", "STEP"),
                   help="sweep the gripper yaw error instead, deg (Experiment 2, 3D MuJoCo)")


def _design(args):
    from ..design import example_design, load_design

    if (args.design is None) == (args.example is None):
        raise GripAlignError(f"{args.command}: give a design file or --example NAME (one of them)")
    return example_design(args.example) if args.example else load_design(args.design)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .core import simulate

    d = _design(args)
    engine, eo = args.engine, None
    if args.yaw is not None:
        engine, eo = "mujoco3d", {"yaw_deg": args.yaw}
    r = simulate(d.problem, d, offset_mm=args.offset, engine=engine, mu_s=args.mu_s,
                 mu_t=args.mu_t, seed=args.seed, tip_radius=args.tip_radius,
                 trajectory=bool(args.animate), engine_options=eo)
    if args.animate:
        from .plots import animate_trial

        animate_trial(r, args.animate)
    if args.json:
        out = r.to_dict()
        out.pop("trajectory")
        print(json.dumps(out, indent=2))
    else:
        print(f"{d.problem.name}, design ({d.method}), offset {args.offset:+.2f} mm, "
              + (f"yaw {args.yaw:+.1f}°, " if args.yaw is not None else "")
              + f"{engine}, mu_s = {r.mu_s:.4f}, mu_t = {r.mu_t:.4f}")
        st = "never" if r.stall_time_s is None else f"at t = {r.stall_time_s:.2f} s"
        print(f"  outcome: {r.outcome}")
        print(f"  jaws stalled {st}, theta = {r.final_theta_deg:.2f}° "
              f"(theta_d = {d.problem.theta_d_deg:.2f}°), tips touching: "
              f"{', '.join(r.contacts) or 'none'}; P {r.p_lift_mm:.2f} mm above the table")
        if r.lifted_theta_deg is not None:
            print(f"  lifted: {'held' if r.held else 'not held'}, moved {r.shift_mm:.3f} mm / "
                  f"{r.shift_deg:.2f}° in the jaws, theta = {r.lifted_theta_deg:.2f}°, "
                  f"tips touching: {', '.join(r.lifted_contacts) or 'none'}")
        if args.animate:
            print(f"  animation written to {args.animate}")
    return 0 if r.success else 1


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..offset import offset_window
    from .sweep import default_offsets, sweep, yaw_sweep

    d = _design(args)
    offs = default_offsets(*args.offsets)
    if args.trials < 1:
        raise GripAlignError(f"--trials: must be >= 1, got {args.trials}")
    if args.processes < 1:
        raise GripAlignError(f"--processes: must be >= 1, got {args.processes}")
    if args.yaws is not None:
        res = yaw_sweep(d.problem, d, yaws_deg=default_offsets(*args.yaws), trials=args.trials,
                        processes=args.processes, progress=not args.no_progress,
                        seed=args.seed, tip_radius=args.tip_radius)
        if args.output:
            import matplotlib

            matplotlib.use("Agg")  # the CLI writes files only
            from .plots import plot_sweep

            ax = plot_sweep(res)
            ax.set_xlabel("gripper yaw error (deg)")
            ax.figure.tight_layout()
            ax.figure.savefig(args.output, dpi=120)
        if args.json:
            print(json.dumps(res.to_dict(), indent=2))
        else:
            print(f"{d.problem.name}, design ({d.method}): simulated Experiment 2 (yaw)")
            print(res.table())
        return 0
    res = sweep(d.problem, d, offsets=offs, trials=args.trials, engine=args.engine,
                processes=args.processes, progress=not args.no_progress, seed=args.seed,
                tip_radius=args.tip_radius)
    mw = offset_window(d.problem, d)
    if args.output:
        import matplotlib

        matplotlib.use("Agg")  # the CLI writes files only
        from .plots import plot_sweep

        ax = plot_sweep(res, model_window_mm=mw)
        ax.figure.tight_layout()
        ax.figure.savefig(args.output, dpi=120)
    if args.json:
        out = res.to_dict()
        out["model_window_mm"] = list(mw)
        print(json.dumps(out, indent=2))
    else:
        print(f"{d.problem.name}, design ({d.method}): simulated Experiment 1")
        print(res.table())
        print(f"model window: [{mw[0]:+.2f}, {mw[1]:+.2f}] mm")
        if args.output:
            print(f"plot written to {args.output}")
    return 0


COMMANDS = {"simulate": cmd_simulate, "sweep": cmd_sweep}
