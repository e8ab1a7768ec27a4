"""``road-env train-agent`` and ``road-env evaluate-agents`` (registered through the ``road_env.commands``
entry-point group: ``agents = "agents.cli:COMMANDS"``)."""

from __future__ import annotations

import argparse
import shlex
import sys

import yaml

from road_env.cli import Command
from road_env.cli_types import float_in, int_at_least, output_file
from road_env.parallel import add_arguments as add_parallel_arguments
from road_env.parallel import ray_address

from .tasks import TASKS, get_task, trainable_tasks
from .tasks.semi_active.env import ACTIONS, REWARDS, ROAD_MODES

__all__ = ["COMMANDS"]


def _configure_train(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        required=True,
        type=output_file((".zip",)),
        help="policy file (.zip); checkpoints go next to it",
    )
    p.add_argument("--road", default="none", choices=ROAD_MODES, help="road information (default: none)")
    p.add_argument(
        "--task",
        default="semi-active",
        choices=trainable_tasks(),
        help="semi-active (default) or active-preview (residual force on the LQG; docs/active_preview.md)",
    )
    p.add_argument("--algo", default="sac", choices=("sac", "ppo"), help="SB3 algorithm (default: sac)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="training seed (default: 0)")
    p.add_argument(
        "--residual", default=None, choices=("skyhook", "hybrid"), help="act as a correction of a controller"
    )
    p.add_argument(
        "--residual-scale",
        type=float_in(0.0, 10.0, low_open=True),
        default=1.0,
        help="multiplies the agent's correction (< 1 keeps it near the controller; default 1)",
    )
    p.add_argument(
        "--action",
        default="damping",
        choices=ACTIONS,
        help="damping: the env's damping command (default); force: a damper force command (clipped-optimal)",
    )
    p.add_argument(
        "--reward", default="wk", choices=REWARDS, help="wk: Wk-weighted heave cost (default); env: the env's"
    )
    p.add_argument(
        "--timesteps", type=int_at_least(1), default=None, help="steps (default: n_timesteps of the YAML)"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a hyperparameter"
    )
    p.add_argument(
        "--checkpoint-every", type=int_at_least(1), default=10000, help="steps between atomic checkpoints"
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint next to --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--backend",
        default="sb3",
        choices=("sb3", "rllib"),
        help="sb3: stable-baselines3 in this process (default); rllib: RLlib with env runners on Ray",
    )
    p.add_argument(
        "--iterations", type=int_at_least(1), default=20, help="rllib: training iterations (default 20)"
    )
    p.add_argument(
        "--env-runners", type=int_at_least(0), default=2, help="rllib: Ray env runners sampling (default 2)"
    )
    p.add_argument("--ray-address", type=ray_address, default=None, help="rllib: an existing Ray cluster")


def _run_train(args: argparse.Namespace) -> int:
    from .train import train_agent

    overrides = {}
    for item in args.set:
        if "=" not in item:
            print(f"road-env train-agent: --set needs KEY=VALUE, got {item!r}", file=sys.stderr)
            return 2
        k, v = item.split("=", 1)
        overrides[k] = yaml.safe_load(v)
    if args.backend == "rllib":
        return _run_train_rllib(args)
    rec = train_agent(
        args.out,
        road=args.road,
        algo=args.algo,
        seed=args.seed,
        residual=args.residual,
        reward=args.reward,
        action=args.action,
        residual_scale=args.residual_scale,
        timesteps=args.timesteps,
        overrides=overrides,
        checkpoint_every=args.checkpoint_every,
        resume=args.resume,
        progress=not args.no_progress,
        command="road-env " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        task=args.task,
    )
    print(f"saved {args.out}: {rec['timesteps']} steps in {rec['train_s']} s")
    return 0


def _run_train_rllib(args: argparse.Namespace) -> int:
    from .rllib import train_rllib

    if args.resume or args.set or args.timesteps is not None:
        raise ValueError(
            "--backend rllib trains for --iterations; --resume, --set and --timesteps are SB3 only"
        )
    rec = train_rllib(
        args.out,
        task=args.task,
        algo=args.algo,
        road=args.road,
        residual=args.residual,
        reward=args.reward,
        action=args.action,
        residual_scale=args.residual_scale,
        seed=args.seed,
        iterations=args.iterations,
        num_env_runners=args.env_runners,
        ray_address=args.ray_address,
        command="road-env " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
    )
    print(
        f"saved {args.out}: {rec['timesteps']} steps ({rec['iterations']} RLlib iterations) in {rec['train_s']} s"
    )
    return 0


def _configure_eval(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--json",
        metavar="PATH",
        type=output_file((".json",)),
        help="write rows and summary as JSON (atomically)",
    )
    p.add_argument(
        "--task",
        default="semi-active",
        choices=tuple(TASKS),
        help="; ".join(t.summary for t in TASKS.values()),
    )
    p.add_argument("--quick", action="store_true", help="1 episode per condition, short sweep (CI)")
    p.add_argument(
        "--episodes", type=int_at_least(1), default=None, help="episodes per condition (default 6, quick 1)"
    )
    p.add_argument(
        "--policy-dir",
        default=None,
        help="semi-active: folder of sac_{none,estimated,true}.zip (default: the shipped ones); active-preview: "
        "folder of active_*_s*.zip (default: research/policies/active of the source checkout)",
    )
    p.add_argument("--no-sweep", action="store_true", help="only B and C at 60 km/h")
    add_parallel_arguments(p)


def _run_eval(args: argparse.Namespace) -> int:
    return get_task(args.task).run_table(args)


COMMANDS = [
    Command(
        "train-agent",
        "train an SB3 agent of a task (SAC/PPO; YAML hyperparameters, checkpoints, --resume) or an RLlib one",
        _configure_train,
        _run_train,
    ),
    Command(
        "evaluate-agents",
        "compare passive, skyhook, groundhook, hybrid, the LQR oracle and the shipped agents on held-out roads",
        _configure_eval,
        _run_eval,
    ),
]


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.cli <command> ...`` (the same commands without the ``road-env`` entry point)."""
    parser = argparse.ArgumentParser(prog="python -m agents.cli")
    sub = parser.add_subparsers(dest="command", required=True)
    for cmd in COMMANDS:
        cmd.configure(sub.add_parser(cmd.name, help=cmd.help))
    args = parser.parse_args(argv)
    return next(c for c in COMMANDS if c.name == args.command).run(args)


if __name__ == "__main__":
    raise SystemExit(main())
