"""`c4il experiment`: the thesis' experiment and its next (every reward, several seeds), tables, figures.

    c4il experiment ip2idp --seeds 6 --timesteps 300000 --workers 2 --out runs/ip2idp
    c4il experiment cheetah2walker --out docs/results/cheetah2walker   # 1e6 steps, 3 seeds, in parts
    c4il experiment report --out runs/ip2idp        # table and plots again, from the runs there
    c4il experiment figures --out runs/ip2idp       # the correspondence figures 3.2, 4.3, 4.4
    c4il experiment gait --out docs/results/cheetah2walker   # foot heights: each mode beside the expert

``ip2idp`` trains the double pendulum learner (InvertedDoublePendulum-v5) from the single
pendulum's demonstration with each reward mode and seed, all with the same settings and budget;
``cheetah2ant`` and ``cheetah2walker`` the Ant-v5 and Walker2d-v5 learners from a running
HalfCheetah's (`c4il_learner.experiments.kinds`). A finished run's small files are also kept in
``--out``'s ``finished/`` (commit them): the same command on a fresh clone skips those runs.
Each (mode, seed) run is its own process (`c4il train`), up to ``--workers`` at a time; a run
already finished is skipped and an interrupted one resumes from its checkpoint, so the same command
finishes an interrupted experiment (`c4il_learner.experiments.runner`). ``--backend ray`` runs each as a Ray
task instead, on a local Ray or the cluster at ``--ray-address``, and a task whose worker died
starts again from its checkpoint (`c4il_learner.experiments.ray_backend`). Every run is evaluated on the
environment's own return and the time balanced, in deterministic episodes (see
`c4il_learner.training.core`), the one yardstick for all modes.

Outputs in ``--out``: ``runs/<mode>_s<seed>/`` (each run's folder), ``results.json`` (every
evaluation of every run, per-mode statistics), ``results.md`` (the tables) and the plots
(``training_reward_<mode>.png`` and ``..._rescaled.png``: figures 4.5 - 4.10;
``evaluation_return.png`` and ``time_balanced.png``: all modes on one axis): see
`c4il_learner.experiments.report`.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from c4il_learner.errors import ConfigError, ExperimentError, LearnerError
from c4il_learner.experiments.kinds import KINDS, ExperimentKind
from c4il_learner.experiments.report import compare_runs, write_report
from c4il_learner.experiments.runner import ExperimentSettings, RunFn, run_experiment
from c4il_learner.training.config import TrainConfig, read_config_file
from c4il_learner.training.rewards import REWARD_MODES
from c4il_learner.training.settings import add_flags, flag_values

#: The TrainConfig settings of every run that `c4il experiment <kind>` takes as flags.
KIND_SETTINGS = (
    "total_timesteps",
    "preset",
    "expert_bag",
    "expert_topic",
    "expert_joint_names",
    "eval_every",
    "eval_episodes",
)


def _int_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the subcommands of `c4il experiment` to ``parser``."""
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    helps = {
        "ip2idp": "single pendulum expert -> double pendulum learner, every reward",
        "cheetah2ant": "HalfCheetah expert -> Ant learner, every reward",
        "cheetah2walker": "HalfCheetah expert -> Walker2d learner (GWIL's pair), every reward",
    }
    for kind in KINDS.values():
        _configure_kind(sub.add_parser(kind.name, help=helps.get(kind.name)), kind)
    rep = sub.add_parser("report", help="write the table and plots again from the runs in --out")
    rep.add_argument("--out", type=Path, default=Path("runs/ip2idp"), help="experiment folder")
    cmp = sub.add_parser("compare", help="evaluations of two experiments' runs side by side (e.g. --graph)")
    cmp.add_argument("reference", type=Path, help="experiment folder, e.g. runs/ip2idp")
    cmp.add_argument("other", type=Path, help="experiment folder, e.g. runs/ip2idp-graph")
    gait = sub.add_parser("gait", help="foot heights of each mode's policy beside the expert's (locomotion)")
    gait.add_argument("--out", type=Path, required=True, help="experiment folder, with its runs/")
    gait.add_argument("--seed", type=int, default=0, help="which seed's policies to draw (default 0)")
    gait.add_argument("--seconds", type=float, default=4.0, help="learner seconds to draw (default 4)")
    fig = sub.add_parser("figures", help="regenerate the correspondence figures 3.2, 4.3, 4.4 into --out")
    fig.add_argument("--out", type=Path, default=Path("runs/ip2idp"), help="folder for the figures")
    fig.add_argument("--preset", default="body", help="correspondence preset: body (default) or thesis")


def _configure_kind(ip: argparse.ArgumentParser, kind: ExperimentKind) -> None:
    """The options of one named experiment, with its defaults."""
    ip.add_argument(
        "--seeds", type=int, default=kind.seeds, help=f"number of seeds, 0..N-1 (default {kind.seeds})"
    )
    ip.add_argument(
        "--seed-list", type=_int_list, default=None, help="explicit seeds, e.g. 0,1,2 (overrides --seeds)"
    )
    ip.add_argument(
        "--modes", default=",".join(kind.modes), help=f"reward modes (default {','.join(kind.modes)})"
    )
    ip.add_argument("--workers", type=int, default=2, help="runs in parallel (default 2)")
    ip.add_argument(
        "--out",
        type=Path,
        default=Path("runs") / kind.name,
        help=f"experiment folder (default runs/{kind.name})",
    )
    # The runs' settings an experiment lets a user change, with the experiment's own defaults.
    add_flags(
        ip,
        TrainConfig,
        only=KIND_SETTINGS,
        defaults={
            "total_timesteps": kind.timesteps,
            "expert_bag": kind.expert_bag,
            **{k: v for k, v in kind.base_config.items() if k in KIND_SETTINGS},
        },
    )
    ip.add_argument(
        "--config", type=Path, default=None, help="JSON file of TrainConfig fields shared by all runs"
    )
    ip.add_argument(
        "--graph",
        nargs="?",
        const="separate",
        choices=["separate", "composed"],
        default=None,
        help="train every run through the ROS node graph: separate processes (default) or composed in one",
    )
    ip.add_argument(
        "--backend",
        choices=["processes", "ray"],
        default="processes",
        help="where runs execute: a pool of --workers processes here (default), or Ray tasks "
        "(a local Ray, or the cluster at --ray-address), --workers at a time",
    )
    ip.add_argument(
        "--ray-address", default=None, help="join this Ray cluster (with --backend ray), e.g. 10.0.0.1:6379"
    )
    ip.add_argument(
        "--ray-retries",
        type=int,
        default=3,
        help="times Ray starts a run again after its worker died; it resumes from its checkpoint (default 3)",
    )
    ip.add_argument("--progress-interval", type=float, default=30.0, help="seconds between progress lines")


def _settings_from_args(args: argparse.Namespace) -> ExperimentSettings:
    modes = tuple(m.strip() for m in str(args.modes).split(",") if m.strip())
    bad = [m for m in modes if m not in REWARD_MODES]
    if bad or not modes:
        raise ConfigError(
            f"--modes {args.modes!r}: expected a comma-separated subset of {list(REWARD_MODES)}"
        )
    seeds = args.seed_list if args.seed_list is not None else tuple(range(args.seeds))
    if not seeds or any(s < 0 for s in seeds):
        raise ConfigError(f"need at least one non-negative seed; got {list(seeds)}")
    kind = KINDS[args.experiment]
    base: dict[str, Any] = dict(kind.base_config)
    base.update(read_config_file(args.config) if args.config is not None else {})
    # Lists, as a --config file and experiment.json hold them.
    base.update(
        {k: list(v) if isinstance(v, tuple) else v for k, v in flag_values(args, TrainConfig).items()}
    )
    # The experiment's budget and demonstration hold over a --config file's unless given as flags.
    base["total_timesteps"] = kind.timesteps if args.total_timesteps is None else args.total_timesteps
    base["expert_bag"] = kind.expert_bag if args.expert_bag is None else args.expert_bag
    base.setdefault("progress_every", 10_000)
    if not Path(base["expert_bag"]).exists():
        raise ConfigError(f"expert demonstration {base['expert_bag']} not found; give one with --expert-bag")
    return ExperimentSettings(
        out_dir=args.out,
        modes=modes,
        seeds=tuple(seeds),
        base_config=base,
        workers=args.workers,
        progress_interval_s=args.progress_interval,
        experiment=kind.name,
    )


def _runner(args: argparse.Namespace) -> RunFn | None:
    """The runner ``--backend`` and ``--graph`` ask for (None: run_experiment's process pool)."""
    if args.backend != "ray" and args.ray_address is not None:
        raise ConfigError("--ray-address needs --backend ray")
    if args.backend == "ray":
        if args.graph:
            raise ConfigError(
                "--backend ray runs in-process training only; --graph runs on this machine's process pool"
            )
        from c4il_learner.experiments.ray_backend import RayRunner

        return RayRunner(args.ray_address, max_retries=args.ray_retries)
    if args.graph:
        from c4il_learner.graph.runner import GraphRunner

        return GraphRunner(args.graph)
    return None


def _interrupt(signum: int, _frame: object) -> None:
    # SIGTERM stops an experiment like Ctrl-C: its runs are stopped too, never left orphaned.
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Run the chosen experiment subcommand; 0 on success, 2 for bad settings, 1 for failed runs."""

    def log(line: str) -> None:
        print(line, flush=True)

    try:
        if args.experiment in KINDS:
            settings = _settings_from_args(args)
            previous = signal.signal(signal.SIGTERM, _interrupt)
            try:
                runner = _runner(args)
                try:
                    run_experiment(settings, runner=runner, log=log)
                finally:
                    closer = getattr(runner, "close", None)
                    if callable(closer):
                        closer()
            finally:
                signal.signal(signal.SIGTERM, previous)
        elif args.experiment == "report":
            stored = args.out / "experiment.json"
            if not stored.exists():
                raise ConfigError(f"{args.out} holds no experiment (no experiment.json)")
            saved = json.loads(stored.read_text())
            write_report(args.out, saved["modes"], saved["seeds"], log=log)
        elif args.experiment == "compare":
            print(compare_runs(args.reference, args.other), end="")
        elif args.experiment == "gait":
            from c4il_learner.experiments.gait import write_gait_figure

            log(f"[gait] wrote {write_gait_figure(args.out, args.seed, args.seconds)}")
        elif args.experiment == "figures":
            from c4il_learner.experiments.figures import write_correspondence_figures

            for path in write_correspondence_figures(args.out, args.preset):
                log(f"[figures] wrote {path}")
    except ExperimentError as exc:
        print(f"c4il experiment: {exc}", file=sys.stderr)
        return 1
    except LearnerError as exc:
        print(f"c4il experiment: error: {exc}", file=sys.stderr)
        return 2
    return 0
