"""``sold-agent train``: the online loop of agent.md §11.

250 random seed steps, then 2 updates after every 25 agent steps; an evaluation (5 deterministic episodes,
success at the last step) every 1,500 agent steps at the next episode boundary, including step 0, each
followed by a checkpoint. Run directory::

    config.json, run.json, episodes.jsonl, evals.jsonl   resolved config and the shared results schema (B4)
    metrics.jsonl, tensorboard/                          train/* and eval/* scalars (step = agent steps)
    videos/eval_<env_steps>.mp4                          the evaluation episodes
    images/<name>_<env_steps>.png                        visualisations on the first update after an evaluation
    checkpoints/latest.pt                                everything needed to continue, replay buffer included
    pretrain/                                            data and SAVi run, when no --savi was given
"""

from __future__ import annotations

import json
import platform
import random
import shutil
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from sold_agent import envs
from sold_agent.agent import EpisodeState, SOLDAgent
from sold_agent.config import PresetName, preset, resolve_device, to_dict
from sold_agent.data.replay import ReplayBuffer
from sold_agent.logging.images import save_png
from sold_agent.logging.metrics_log import MetricsLog
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint, restore_rng, rng_state, save_checkpoint
from sold_agent.train.pretrain import hardware, savi_from_state

LOGS = ("metrics.jsonl", "episodes.jsonl", "evals.jsonl")


@dataclass
class TrainRun:
    """Train SOLD online on one env. Without --savi a SAVi is pre-trained first (collect + pretrain)."""

    env: str
    """a registered id, e.g. SOLD/ReachSpecific-v0"""
    steps: int = 100_000
    """agent steps (simulator steps = agent steps × action repeat)"""
    preset: PresetName = "paper"
    seed: int = 0
    device: str = "auto"
    out: Path | None = None
    """run directory (default runs/<sold|sold-wo-oce>/<env>/seed<k>)"""
    savi: Path | None = None
    """a pre-trained SAVi checkpoint (sold-agent pretrain); its model sizes must match the preset"""
    autoencoder: Literal["savi", "cnn"] = "savi"
    """'cnn': the w/o-OCE ablation's autoencoder (A8), trained online from scratch"""
    resume: bool = False
    overwrite: bool = False
    """delete a non-empty run directory first"""
    pretrain_episodes: int = 400
    pretrain_steps: int | None = None
    """SAVi pre-training steps when no --savi is given (default: the preset's schedule length)"""
    replay_on_disk: bool = False
    """keep replay observations in a memmap under <out>/replay/ instead of RAM (long runs)"""
    tensorboard: bool = True
    progress: bool | None = None


def method_name(run: TrainRun) -> str:
    """The method in the results: SOLD, or the w/o-OCE ablation with the CNN autoencoder (B3)."""
    return "sold" if run.autoencoder == "savi" else "sold-wo-oce"


def _run_dir(run: TrainRun) -> Path:
    from sold_envs.protocol import run_dir_for

    out = Path(run.out) if run.out else run_dir_for("runs", method_name(run), run.env, run.seed)
    if run.resume:
        if not (out / "checkpoints" / "latest.pt").exists():
            raise CheckpointError(f"--resume: {out} has no checkpoints/latest.pt")
        return out
    if out.exists() and any(out.iterdir()):
        if not run.overwrite:
            raise FileExistsError(f"{out} is not empty; pass --resume to continue it or --overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _load_autoencoder(agent: SOLDAgent, path: Path) -> None:
    """Load a pre-trained SAVi into the agent; one of another slot count, slot size or image size is refused."""
    state = load_checkpoint(path)
    if state.get("kind") != "pretrain":
        raise CheckpointError(f"{path} is a {state.get('kind')!r} checkpoint, not a SAVi pre-training one")
    expected = agent.preset.savi
    for name in ("num_slots", "slot_dim", "image_size"):
        got = state["config"].get(f"savi.{name}")
        if got != getattr(expected, name):
            raise CheckpointError(
                f"{path}: SAVi {name} {got} does not match the {agent.preset.name} preset's {getattr(expected, name)}"
            )
    model = savi_from_state(state)
    try:
        agent.autoencoder.load_state_dict(model.state_dict())
    except RuntimeError as error:
        raise CheckpointError(f"{path}: the SAVi does not fit the {agent.preset.name} preset ({error})") from error


def _pretrain_first(run: TrainRun, out: Path, device: str) -> Path:
    from sold_agent.data.collect import collect
    from sold_agent.train.pretrain import PretrainRun, pretrain

    data, savi_run = out / "pretrain" / "data", out / "pretrain" / "savi"
    print(f"no --savi: collecting {run.pretrain_episodes} random episodes and pre-training SAVi in {out / 'pretrain'}")
    env = envs.make_env(run.env)
    segmentation = envs.has_segmentation(env)
    env.close()
    collect(run.env, run.pretrain_episodes, data, segmentation=segmentation, seed=run.seed, progress=run.progress)
    steps = run.pretrain_steps or preset(run.preset).pretrain.schedule_steps
    pretrain(
        PretrainRun(
            data=data,
            out=savi_run,
            steps=steps,
            preset=run.preset,
            seed=run.seed,
            device=device,
            tensorboard=run.tensorboard,
            progress=run.progress,
        )
    )
    return savi_run / "checkpoints" / "best.pt"


def run_info(run: TrainRun, env: Any, config: dict, device: str):
    from sold_agent import __version__
    from sold_envs import __version__ as envs_version
    from sold_envs.protocol import RunInfo, config_sha256, cpu_description, git_sha

    unwrapped = env.unwrapped
    repeat = int(unwrapped.action_repeat)
    return RunInfo(
        method=method_name(run),
        method_version=__version__,
        env_id=run.env,
        seed=run.seed,
        action_repeat=repeat,
        episode_length=int(unwrapped.max_episode_steps),
        observation_shape=list(env.observation_space.shape),
        budget_env_steps=run.steps * repeat,
        config=config,
        config_sha256=config_sha256(config),
        sold_envs_version=envs_version,
        preset=run.preset,
        git_sha=git_sha(__file__),
        # the random episodes behind a SAVi pre-trained by this command (25 agent steps each)
        pretrain_env_steps=0 if run.savi or run.autoencoder == "cnn" else run.pretrain_episodes * 25 * repeat,
        host=platform.node(),
        device=cpu_description() if device == "cpu" else f"{device} ({torch.cuda.get_device_name(device)})",
        start_time=datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )


def evaluate_policy(agent: SOLDAgent, env: Any, episodes: int, seed: int, video: bool) -> dict[str, Any]:
    """Deterministic episodes (the actor's mean). -> returns, final/any success (None without a signal), frames."""
    returns, finals, anys, frames = [], [], [], []
    has_success = True
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        state = agent.observe(EpisodeState(), obs, True)
        total, success_any, done = 0.0, False, False
        if video:
            frames.append(obs)
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(state, "eval"))
            done = terminated or truncated
            total += float(reward)
            has_success &= "success" in info
            success_any |= bool(info.get("success", False))
            if video:
                frames.append(obs)
            if not done:
                state = agent.observe(state, obs, False)
        returns.append(total)
        finals.append(bool(info.get("success", False)))
        anys.append(success_any)
    return {
        "returns": returns,
        "success_final": finals if has_success else None,
        "success_any": anys if has_success else None,
        "frames": frames,
    }


def _rng_state(rng: np.random.Generator, generator: torch.Generator, env: Any) -> dict[str, Any]:
    """The pre-training RNG states (python, numpy, torch, CUDA, replay generator), the random-action
    generator, and the env's np_random as it is before the next reset."""
    return {
        **rng_state(generator),
        "actions": rng.bit_generator.state,
        "env": env.unwrapped.np_random.bit_generator.state,
    }


def video_frames(frames: list[np.ndarray]) -> list[np.ndarray]:
    """64×64 observations upscaled 4× (nearest) for the eval videos."""
    return [np.kron(f, np.ones((4, 4, 1), np.uint8)) for f in frames]


def _evaluate(agent, eval_env, loop, index: int, step: int, repeat: int, out: Path, writer, log, bar) -> dict:
    """Evaluation episodes (seeds derived from the evaluation index) into evals.jsonl, metrics and a video."""
    from sold_envs.media import write_video
    from sold_envs.protocol import EvalRecord, eval_episode_seed

    # episode i is reset with eval_episode_seed(index, i), the protocol's seeds shared by every method
    result = evaluate_policy(agent, eval_env, loop.eval_episodes, eval_episode_seed(index, 0), loop.video)
    env_steps = step * repeat
    record = EvalRecord.from_episodes(
        env_steps,
        result["returns"],
        result["success_final"],
        result["success_any"],
        time.time(),
        "checkpoints/latest.pt",
    )
    writer.eval(record)
    values = {"eval/episode_return": record.return_mean}
    if record.success_rate is not None:
        values["eval/success_rate"] = record.success_rate
    log.log(step, values, env_steps=env_steps)
    if loop.video and result["frames"]:
        write_video(out / "videos" / f"eval_{env_steps}.mp4", video_frames(result["frames"]), fps=10)
    success = f", success {record.success_rate:.0%}" if record.success_rate is not None else ""
    bar.write(f"eval at {env_steps} env steps: return {record.return_mean:.2f}{success}", file=sys.stdout)
    return values


def train(run: TrainRun) -> dict[str, Any]:
    from sold_envs.protocol import EpisodeRecorder, RunWriter, relative_path

    if run.steps < 1:
        raise ValueError("--steps must be >= 1")
    chosen = preset(run.preset, run.autoencoder)
    device = resolve_device(run.device)
    env = envs.make_env(run.env)
    eval_env = envs.make_env(run.env)
    out = _run_dir(run)
    learn, loop = chosen.learn, chosen.loop
    action_dim = int(np.prod(env.action_space.shape))
    random.seed(run.seed)
    torch.manual_seed(run.seed)
    agent = SOLDAgent(chosen, action_dim, device)
    config = {
        "preset": run.preset,
        "env": run.env,
        "steps": run.steps,
        "seed": run.seed,
        **{k: to_dict(getattr(chosen, k)) for k in ("savi", "dynamics", "sat", "learn", "loop")},
    }
    if run.autoencoder == "cnn" and run.savi is None:
        config["savi_checkpoint"] = None
    else:
        # relative to the working directory where it lies below it: no machine's absolute paths in run.json
        config["savi_checkpoint"] = relative_path(run.savi) if run.savi else "pretrain/savi/checkpoints/best.pt"
    if not run.resume:
        if run.savi is not None:
            _load_autoencoder(agent, run.savi)
        elif run.autoencoder == "savi":
            _load_autoencoder(agent, _pretrain_first(run, out, str(device)))
        (out / "config.json").write_text(json.dumps({**config, "hardware": hardware()}, indent=2) + "\n")
    writer = RunWriter(out)
    episode_len = int(env.unwrapped.max_episode_steps)
    capacity = min(loop.replay_capacity, run.steps + run.steps // episode_len + 2)
    replay = ReplayBuffer(
        capacity,
        tuple(env.observation_space.shape),
        action_dim,
        directory=out / "replay" if run.replay_on_disk else None,
    )
    rng = np.random.default_rng(run.seed)
    generator = torch.Generator().manual_seed(run.seed)
    low, high = env.action_space.low, env.action_space.high
    step, next_eval, evals_done, last_eval_step = 0, 0, 0, -1
    sums: dict[str, float] = {}
    count, last_return, pending_report, first_reset = 0, None, False, True
    start_env_steps, start_episode = 0, 0
    if run.resume:
        state = load_checkpoint(out / "checkpoints" / "latest.pt", map_location=device)
        saved = state.get("config", {}) if state.get("kind") == "train" else None
        current = json.loads(json.dumps(config))
        differs = (
            None
            if saved is None
            else sorted(k for k in set(saved) | set(current) if k != "steps" and saved.get(k) != current.get(k))
        )
        if saved is None or differs:
            raise CheckpointError(
                f"{out / 'checkpoints' / 'latest.pt'} was written by a different configuration ({differs}); "
                "only --steps may change on --resume"
            )
        agent.load_training_state(state["agent"])
        replay.load_state_dict(state["replay"])
        step, next_eval, evals_done, last_eval_step = state["counters"]
        count, last_return, pending_report, first_reset = state["loop"]
        sums = dict(state["sums"])
        start_env_steps, start_episode = state["recorder"]
        restore_rng(state["rng"], generator)
        rng.bit_generator.state = state["rng"]["actions"]
        env.unwrapped.np_random.bit_generator.state = state["rng"]["env"]  # as it was before the next reset
        for name, size in state["logs"].items():  # drop what was written after the checkpoint
            if (out / name).exists():
                with open(out / name, "r+b") as handle:
                    handle.truncate(size)
    else:
        writer.write_run_info(run_info(run, env, config, str(device)))
    recorder = EpisodeRecorder(env, writer, start_env_steps=start_env_steps, start_episode=start_episode)
    log = MetricsLog(out, tensorboard=run.tensorboard)
    repeat = int(env.unwrapped.action_repeat)
    zeros = np.zeros(action_dim, np.float32)
    episode, last_eval, need_reset = EpisodeState(), {}, True
    bar = tqdm(
        total=run.steps,
        initial=step,
        unit="step",
        desc=f"train {run.env}",
        disable=None if run.progress is None else not run.progress,
    )
    start_wall, start_step = time.time(), step
    try:
        while True:
            if need_reset:  # an episode boundary: evaluate and checkpoint here, then reset
                final = step >= run.steps
                if step >= next_eval or (final and last_eval_step != step):
                    last_eval = _evaluate(agent, eval_env, loop, evals_done, step, repeat, out, writer, log, bar)
                    evals_done, last_eval_step = evals_done + 1, step
                    while next_eval <= step:
                        next_eval += loop.eval_every
                    pending_report = loop.report
                    save_checkpoint(
                        out / "checkpoints" / "latest.pt",
                        {
                            "kind": "train",
                            "config": json.loads(json.dumps(config)),
                            "counters": [step, next_eval, evals_done, last_eval_step],
                            "loop": [count, last_return, pending_report, first_reset],
                            "sums": sums,
                            "agent": agent.training_state(),
                            "replay": replay.state_dict(),
                            "recorder": [recorder.env_steps, recorder.episodes],
                            "rng": _rng_state(rng, generator, env),
                            "logs": {n: (out / n).stat().st_size if (out / n).exists() else 0 for n in LOGS},
                        },
                    )
                if final:
                    break
                obs, _ = recorder.reset(seed=run.seed if first_reset else None)
                first_reset, need_reset = False, False
                episode = agent.observe(EpisodeState(), obs, True)
                replay.add(obs, zeros, 0.0, True, False)
            if step < loop.seed_steps:
                action = rng.uniform(low, high).astype(np.float32)
            else:
                action = agent.act(episode, "train")
            obs, reward, terminated, truncated, _ = recorder.step(action)
            step += 1
            bar.update(1)
            need_reset = terminated or truncated
            replay.add(obs, action, float(reward), False, need_reset)
            if need_reset:
                last_return = recorder.last_record.return_
            else:
                episode = agent.observe(episode, obs, False)
            if step >= loop.seed_steps and step % loop.train_every == 0 and replay.can_sample(learn.seq_len):
                for _ in range(loop.updates):
                    window = replay.sample(learn.batch_size, learn.seq_len, generator)
                    for key, value in agent.train_step(window).items():
                        sums[key] = sums.get(key, 0.0) + value
                    count += 1
                    if pending_report:
                        for name, image in agent.report(window).items():
                            save_png(image, out / "images" / f"{name}_{step * repeat}.png")
                            log.image(f"report/{name}", image, step)
                        pending_report = False
            if step % loop.log_every == 0:
                values = {k: v / count for k, v in sums.items()} if count else {}
                values.update(
                    {
                        "train/buffer_size": float(replay.size),
                        "train/num_episodes": float(recorder.episodes),
                        "train/num_steps": float(step),
                    }
                )
                if last_return is not None:
                    values["train/episode_return"] = last_return
                log.log(step, values, env_steps=step * repeat)
                sums, count = {}, 0
                rate = (step - start_step) / max(time.time() - start_wall, 1e-9)
                shown = f", eval return {last_eval['eval/episode_return']:.2f}" if last_eval else ""
                bar.set_postfix_str(f"{rate:.1f} steps/s{shown}")
    finally:
        bar.close()
        log.close()
        env.close()
        eval_env.close()
    writer.finish()
    return last_eval
