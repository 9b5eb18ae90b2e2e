"""Train SheepRL's DreamerV3 (``dreamer_v3_5``, B1) on one of our envs into the shared results schema.

    python -m baselines.dreamerv3.train --env SOLD/ReachSpecific-v0 --seed 0 [--preset paper|small|smoke]
        [--env-steps N] [--out RUN_DIR] [hydra overrides, e.g. fabric.accelerator=cuda]

``--preset`` is the scale tier run.json records, the same names in every method: ``paper`` (the paper's
12M, ``configs/exp/ours_dreamerv3_12m.yaml``), ``small`` (SheepRL's smallest stock size, 1M, with the stock
batch: ``ours_dreamerv3_small.yaml``) and ``smoke`` (CI only, never a result); the size is in the config.

The run directory gets ``run.json`` (with SheepRL's fully resolved config), ``episodes.jsonl`` (written by
the protocol recorder inside SheepRL's envs) and ``evals.jsonl`` (every checkpoint, by
``callback.EvalCheckpointCallback``); SheepRL's own logs, config and checkpoints go to ``<out>/sheeprl``.
SheepRL's ``env.action_repeat`` must stay 1 (our envs repeat actions themselves, B1): anything else is
refused before training.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path
from typing import Any

CONFIGS = Path(__file__).resolve().parent / "configs"
# The scale tier (run.json's preset) -> our exp config; smoke: CI only, never a result.
PRESETS = {"paper": "ours_dreamerv3_12m", "small": "ours_dreamerv3_small", "smoke": "ours_dreamerv3_smoke"}
METHOD = "dreamerv3-sheeprl"


def check_config(resolved: dict[str, Any]) -> None:
    """Refuse settings that break the suite's protocol; ``resolved`` is the composed config as plain data.

    ``env.action_repeat`` must be 1: our envs repeat every action twice themselves (E6, B1), so SheepRL's
    ``ActionRepeat`` wrapper would double it and every step count with it.
    """
    repeat = resolved["env"].get("action_repeat")
    if repeat != 1:
        raise SystemExit(
            f"env.action_repeat={repeat} is refused: it must be 1 inside SheepRL, because the suite's envs "
            "repeat each action themselves (x2, the paper's protocol); drop the env.action_repeat override"
        )
    num_envs = int(resolved["env"]["num_envs"])
    if num_envs < 1:
        raise SystemExit(f"env.num_envs must be >= 1, got {num_envs}")


RUN_DIR = "<run>"  # how run.json's config writes the run folder, so that no machine's path is committed


def portable(value: Any, run_dir: Path) -> Any:
    """``value`` (the resolved config, plain data) with every path into ``run_dir`` written as ``<run>/...``."""
    if isinstance(value, dict):
        return {k: portable(v, run_dir) for k, v in value.items()}
    if isinstance(value, list):
        return [portable(v, run_dir) for v in value]
    if isinstance(value, str) and (value == str(run_dir) or value.startswith(f"{run_dir}/")):
        return RUN_DIR + value[len(str(run_dir)) :]
    return value


def set_search_path() -> None:
    """Our configs first, then SheepRL's (read by SheepRL's Hydra search-path plugin, baselines.md §2.2)."""
    os.environ["SHEEPRL_SEARCH_PATH"] = f"file://{CONFIGS};pkg://sheeprl.configs"


def compose(overrides: list[str]) -> Any:
    """SheepRL's training config with our exp/env files and ``overrides``, as an OmegaConf DictConfig."""
    set_search_path()
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="sheeprl.configs", version_base="1.3"):
        return hydra_compose(config_name="config", overrides=overrides)


def env_facts(env_id: str) -> dict[str, Any]:
    """Action repeat, episode length (agent steps) and observation shape of a registered id."""
    import gymnasium

    import sold_envs  # noqa: F401
    from sold_envs.protocol import action_repeat_of

    env = gymnasium.make(env_id)
    try:
        return {
            "action_repeat": action_repeat_of(env),
            "episode_length": int(env.unwrapped.max_episode_steps),
            "observation_shape": list(env.observation_space.shape),
        }
    finally:
        env.close()


def device_name(accelerator: str) -> str:
    import torch

    if accelerator in ("cuda", "gpu") or (accelerator == "auto" and torch.cuda.is_available()):
        return torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cuda (unavailable)"
    from sold_envs.protocol import cpu_description

    return cpu_description()


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(prog="python -m baselines.dreamerv3.train", description=__doc__.split("\n")[0])
    parser.add_argument("--env", required=True, help="a registered id, e.g. SOLD/PickDistinct-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--preset",
        choices=list(PRESETS),
        default="paper",
        help="scale tier: paper (12M), small (1M, stock batch), smoke (CI only, never a result)",
    )
    parser.add_argument("--env-steps", type=int, default=None, help="simulator steps (default: the preset's)")
    parser.add_argument("--out", type=Path, default=None, help="run directory (default runs/<method>/<env>/seed<k>)")
    parser.add_argument("--overwrite", action="store_true", help="delete a non-empty run directory first")
    args, overrides = parser.parse_known_args(argv)
    unknown = [o for o in overrides if o.startswith("-")]
    if unknown:
        parser.error(f"unknown options {unknown}; hydra overrides are written key=value")
    return args, overrides


def main(argv: list[str] | None = None) -> Path:
    import shutil

    from omegaconf import OmegaConf

    from sold_envs import __version__ as envs_version
    from sold_envs.protocol import EvalProtocol, RunInfo, RunWriter, config_sha256, git_sha, now, run_dir_for

    args, overrides = parse(sys.argv[1:] if argv is None else argv)
    out = (args.out or run_dir_for("runs", METHOD, args.env, args.seed)).resolve()
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            raise SystemExit(f"{out} is not empty; pass --overwrite to replace it")
        shutil.rmtree(out)
    facts = env_facts(args.env)
    repeat = facts["action_repeat"]
    ours = [
        f"exp={PRESETS[args.preset]}",
        f"env.id={args.env}",
        f"seed={args.seed}",
        f"env.wrapper.run_dir={out}",
        f"log_root={out / 'sheeprl'}",
        "root_dir=dreamer_v3_5",
        "run_name=train",
        f"num_threads={os.cpu_count()}",
    ]
    if args.env_steps is not None:
        if args.env_steps % repeat:
            raise SystemExit(f"--env-steps {args.env_steps} is not a multiple of the action repeat {repeat}")
        ours.append(f"algo.total_steps={args.env_steps // repeat}")
    cfg = compose(ours + overrides)  # the user's overrides come last and win
    resolved = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    check_config(resolved)  # before run.json is written or SheepRL starts
    callback = next(c for c in resolved["fabric"]["callbacks"] if c["_target_"].endswith("EvalCheckpointCallback"))
    writer = RunWriter(out)
    info = RunInfo(
        method=METHOD,
        method_version=f"sheeprl {_sheeprl_version()}, algo {resolved['algo']['name']}",
        env_id=args.env,
        seed=args.seed,
        action_repeat=repeat,
        episode_length=facts["episode_length"],
        observation_shape=facts["observation_shape"],
        budget_env_steps=int(resolved["algo"]["total_steps"]) * repeat,
        config=portable(resolved, out),
        config_sha256=config_sha256(portable(resolved, out)),
        sold_envs_version=envs_version,
        preset=args.preset,
        eval_protocol=EvalProtocol(
            every_env_steps=int(resolved["checkpoint"]["every"]) * repeat, n_episodes=int(callback["n_episodes"])
        ),
        git_sha=git_sha(__file__),
        host=platform.node(),
        device=device_name(str(resolved["fabric"]["accelerator"])),
        start_time=now(),
    )
    writer.write_run_info(info)
    _run_sheeprl(cfg)
    writer.finish()
    print(f"{METHOD}: results in {out}")
    return out


def _sheeprl_version() -> str:
    from importlib.metadata import version

    return version("sheeprl")


def _run_sheeprl(cfg: Any) -> None:
    """What ``sheeprl.cli.run`` does after Hydra composed the config: resolve, check, run."""
    from omegaconf import OmegaConf
    from sheeprl.cli import check_configs, run_algorithm
    from sheeprl.utils.utils import dotdict

    cfg = dotdict(OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True))
    check_configs(cfg)
    run_algorithm(cfg)


if __name__ == "__main__":
    main()
