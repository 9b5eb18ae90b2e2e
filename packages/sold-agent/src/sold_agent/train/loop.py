"""``sold-agent train``: the online loop of agent.md §11.

250 random seed steps, then 2 updates after every 25 agent steps; an evaluation (5 deterministic episodes,
success at the last step) every 1,500 agent steps at the next episode boundary, including step 0, each
followed by a checkpoint. Run directory::

    config.json, run.json, episodes.jsonl, evals.jsonl   resolved config and the shared results schema (B4)
    metrics.jsonl, tensorboard/                          train/* and eval/* scalars (step = agent steps)
    videos/eval_<env_steps>.mp4                          the evaluation episodes
    images/<name>_<env_steps>.png                        visualisations on the first update after an evaluation
    checkpoints/latest.pt                                everything needed to continue, replay buffer included
    pretrain/                                            data and the SAVi (pretrain/savi/) or CNN (pretrain/cnn/)
                                                         pre-training run, when no checkpoint was given
"""

from __future__ import annotations

import json
import random
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from sold_agent import envs
from sold_agent.agent import EpisodeState, SOLDAgent
from sold_agent.behavior.imitation import OracleWindows, oracle_window_length
from sold_agent.config import PRETRAIN_EPISODE_FRAMES, preset, resolve_device, to_dict
from sold_agent.data.collect import episode_player, handoff_steps, scripted_action
from sold_agent.data.replay import ReplayBuffer
from sold_agent.logging.images import save_png
from sold_agent.logging.metrics_log import MetricsLog
from sold_agent.train.autoencoder_init import (
    check_autoencoder_flags,
    load_autoencoder,
    pretrain_episodes,
    pretrained_checkpoint,
)
from sold_agent.train.checkpoint import (
    LEGACY_DEFAULTS,
    CheckpointError,
    load_checkpoint,
    restore_rng,
    rng_state,
    save_checkpoint,
)
from sold_agent.train.pretrain import hardware
from sold_agent.train.pretrain_target import data_env_steps, mask_supervision_of
from sold_agent.train.run import TrainRun, run_dir, run_info, run_path

LOGS = ("metrics.jsonl", "episodes.jsonl", "evals.jsonl")


def replay_capacity(limit: int, steps: int, episode_len: int) -> int:
    """Replay steps a run of ``steps`` agent steps needs: a run ends at the first episode boundary at or after
    ``steps``, and each episode stores its first frame too, so ceil(steps / len) episodes of len + 1 steps (at
    most ``limit``, the preset's capacity). Enough that no episode is evicted before ``limit``: a run given
    more steps later samples what an uninterrupted run would (issue 20, item 5: 110 steps used to get 116,
    and the 5th episode evicted the 1st)."""
    episodes = -(-steps // episode_len)
    return min(limit, episodes * (episode_len + 1))


def env_kwargs(run: TrainRun) -> dict[str, Any]:
    """R22: a state-slot run's envs render no observation (``pixels=False``): its agent reads the scene from
    ``info``, and rendering was most of an env step (Reach: 8.4 ms against 1.3, benchmarks/state_steps.py).
    The episodes, rewards and slots are the same; the replay's observations are empty and there are no eval
    videos. A resumed run whose run.json records frames (it began before R22) keeps rendering, so that its
    replay loads."""
    if run.autoencoder != "state" or not envs.is_task(run.env):
        return {}
    info = run_path(run) / "run.json"
    if run.resume and info.exists() and json.loads(info.read_text()).get("observation_shape") != [0]:
        return {}
    return {"pixels": False}


def evaluate_policy(agent: SOLDAgent, env: Any, episodes: int, seed: int, video: bool) -> dict[str, Any]:
    """Deterministic episodes (the actor's mean). -> returns, final/any success (None without a signal), frames."""
    returns, finals, anys, frames = [], [], [], []
    has_success = True
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        state = agent.observe(EpisodeState(), obs, True, info)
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
                state = agent.observe(state, obs, False, info)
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
    video = loop.video and len(eval_env.observation_space.shape) == 3  # R22's envs have no frames to show
    result = evaluate_policy(agent, eval_env, loop.eval_episodes, eval_episode_seed(index, 0), video)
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
    if video and result["frames"]:
        write_video(out / "videos" / f"eval_{env_steps}.mp4", video_frames(result["frames"]), fps=10)
    success = f", success {record.success_rate:.0%}" if record.success_rate is not None else ""
    bar.write(f"eval at {env_steps} env steps: return {record.return_mean:.2f}{success}", file=sys.stdout)
    return values


def _cached(agent: SOLDAgent, episode: EpisodeState) -> dict[str, np.ndarray]:
    """The replay's slot-cache entry for the latest frame: the slots the policy saw (R2), (N, D) float32."""
    if not agent.uses_slot_cache:
        return {}
    return {"slots": episode.history[-1][0].float().cpu().numpy()}


def _config(run: TrainRun, chosen: Any) -> dict[str, Any]:
    """The resolved configuration of a run, as written to config.json, run.json and every checkpoint."""
    from sold_envs.protocol import relative_path

    config = {
        "preset": run.preset,
        "env": run.env,
        "steps": run.steps,
        "seed": run.seed,
        **{k: to_dict(getattr(chosen, k)) for k in ("savi", "dynamics", "sat", "learn", "loop")},
    }
    if run.autoencoder != "savi" and run.savi is None:
        config["savi_checkpoint"] = None
    else:
        # relative to the working directory where it lies below it: no machine's absolute paths in run.json
        config["savi_checkpoint"] = relative_path(run.savi) if run.savi else "pretrain/savi/checkpoints/best.pt"
        if run.savi and run.autoencoder == "savi" and mask_supervision_of(Path(run.savi)) > 0:
            config["savi_mask_supervision"] = mask_supervision_of(Path(run.savi))  # S5: privileged masks
    pretrains_here = run.autoencoder != "state" and not run.from_scratch and (run.savi or run.cnn) is None
    if pretrains_here:  # what the SAVi (or CNN) it pre-trains first learns from: the preset's count or the user's
        episodes = pretrain_episodes(run)
        config["pretrain_data"] = {
            "episodes": episodes,
            "frames": episodes * PRETRAIN_EPISODE_FRAMES,
            "chosen_by": "preset" if run.pretrain_episodes is None else "--pretrain-episodes",
        }
    if run.autoencoder == "cnn":
        # w/o OCE in "the same general framework" as SOLD (baselines.md §4): its CNN pre-trained on random
        # episodes with SAVi's recipe, or (--from-scratch) trained online from its initialisation
        config["autoencoder_init"] = "scratch" if run.from_scratch else "pretrained"
        default = None if run.from_scratch else "pretrain/cnn/checkpoints/best.pt"
        config["cnn_checkpoint"] = relative_path(run.cnn) if run.cnn else default
    return config


def _one_of(flag: str, value: Any, allowed: Any) -> Any:
    if value not in allowed:
        raise ValueError(f"{flag} must be one of {list(allowed)}, got {value!r}")
    return value


def _weight(flag: str, value: float) -> float:
    if not value >= 0:  # also refuses nan
        raise ValueError(f"{flag} must be >= 0, got {value}")
    return value


def _with_run_flags(chosen: Any, run: TrainRun) -> Any:
    """The preset with --seed-policy and --seed-steps (R12), --seed-decoys (R20), --scripted-every (R13),
    --handoff-every (R16), --actor-gradient (R14), --replay-actor-weight (R15), --oracle-bc-weight (R17),
    --oracle-bc-moving-weight (R19), --actor-pretrain (R18), --actor-pretrain-windows (R21), --oracle-advice
    (R23), --entropy-weight and --num-slots (S6) applied where given, checked."""
    import dataclasses

    from sold_agent.config import ACTOR_GRADIENTS, ACTOR_PRETRAIN_WINDOWS
    from sold_agent.data.collect import POLICIES

    loop = chosen.loop
    if run.seed_policy is not None:
        loop = dataclasses.replace(loop, seed_policy=_one_of("--seed-policy", run.seed_policy, POLICIES))
    if run.seed_steps is not None:
        if run.seed_steps < 0:
            raise ValueError(f"--seed-steps must be >= 0, got {run.seed_steps}")
        loop = dataclasses.replace(loop, seed_steps=run.seed_steps)
    if run.seed_decoys is not None:
        try:  # LoopConfig checks it: >= 0, and only with R12's --seed-policy thirds
            loop = dataclasses.replace(loop, seed_decoys=run.seed_decoys)
        except ValueError as error:
            raise ValueError(f"--seed-decoys {run.seed_decoys}: {error}") from error
    if run.scripted_every is not None:
        if run.scripted_every < 0 or run.scripted_every == 1:
            raise ValueError(
                "--scripted-every must be 0 (off) or >= 2 (1 would leave the actor no episode), "
                f"got {run.scripted_every}"
            )
        loop = dataclasses.replace(loop, scripted_every=run.scripted_every)
    if run.handoff_every is not None:
        try:  # LoopConfig checks it: >= 0, and coprime with R13's --scripted-every
            loop = dataclasses.replace(loop, handoff_every=run.handoff_every)
        except ValueError as error:
            raise ValueError(f"--handoff-every {run.handoff_every}: {error}") from error
    learn = chosen.learn
    if run.actor_gradient is not None:
        gradient = _one_of("--actor-gradient", run.actor_gradient, ACTOR_GRADIENTS)
        learn = dataclasses.replace(learn, actor_gradient=gradient)
    if run.entropy_weight is not None:
        learn = dataclasses.replace(learn, entropy=_weight("--entropy-weight", run.entropy_weight))
    if run.replay_actor_weight is not None:
        learn = dataclasses.replace(
            learn, replay_actor_weight=_weight("--replay-actor-weight", run.replay_actor_weight)
        )
    if run.oracle_bc_weight is not None:
        learn = dataclasses.replace(learn, oracle_bc_weight=_weight("--oracle-bc-weight", run.oracle_bc_weight))
    if run.oracle_bc_moving_weight is not None:
        try:  # LearnConfig checks it: > 0
            learn = dataclasses.replace(learn, oracle_bc_moving_weight=run.oracle_bc_moving_weight)
        except ValueError as error:
            raise ValueError(f"--oracle-bc-moving-weight {run.oracle_bc_moving_weight}: {error}") from error
        if not learn.oracle_bc_weight > 0:
            raise ValueError("--oracle-bc-moving-weight (R19) weighs R17's loss: it needs --oracle-bc-weight")
    if run.actor_pretrain is not None:
        try:
            loop = dataclasses.replace(loop, actor_pretrain_updates=run.actor_pretrain)
        except ValueError as error:
            raise ValueError(f"--actor-pretrain {run.actor_pretrain}: {error}") from error
    if run.actor_pretrain_windows is not None:
        windows = _one_of("--actor-pretrain-windows", run.actor_pretrain_windows, ACTOR_PRETRAIN_WINDOWS)
        loop = dataclasses.replace(loop, actor_pretrain_windows=windows)
        if not loop.actor_pretrain_updates:
            raise ValueError("--actor-pretrain-windows (R21) draws R18's cloning windows: it needs --actor-pretrain")
    if run.oracle_advice is not None:
        loop = dataclasses.replace(loop, oracle_advice=bool(run.oracle_advice))
    if loop.oracle_advice and not learn.oracle_bc_weight > 0:
        raise ValueError("--oracle-advice (R23) relabels R17's imitation targets: it needs --oracle-bc-weight")
    if loop.actor_pretrain_updates and not (learn.oracle_bc_weight > 0 and loop.seed_policy != "random"):
        raise ValueError(
            "--actor-pretrain (R18) clones the oracle's seed steps: it needs --oracle-bc-weight (R17) and "
            "--seed-policy thirds (R12)"
        )
    savi = chosen.savi
    if run.num_slots is not None:
        if run.autoencoder != "savi":
            raise ValueError(f"--num-slots is SAVi's slot count; --autoencoder {run.autoencoder} has none to set")
        if run.num_slots < 1:
            raise ValueError(f"--num-slots must be >= 1, got {run.num_slots}")
        savi = dataclasses.replace(savi, num_slots=run.num_slots)
    return dataclasses.replace(chosen, loop=loop, learn=learn, savi=savi)


def _legacy_config(saved: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint config as this version writes it: w/o-OCE runs from before the pre-trained CNN were
    all trained from scratch; runs from before ``loop.pretrain_frames`` counted pre-training episodes only
    (and recorded no ``pretrain_data``, which is then not compared); every other entry added later takes
    its value of before (``LEGACY_DEFAULTS``, shared with the pre-training's check)."""
    for dotted, value in LEGACY_DEFAULTS.items():
        section, key = dotted.split(".", 1)
        if isinstance(saved.get(section), dict) and key not in saved[section]:
            saved = {**saved, section: {**saved[section], key: value}}
    if saved.get("learn", {}).get("autoencoder") == "cnn" and "autoencoder_init" not in saved:
        return {**saved, "autoencoder_init": "scratch", "cnn_checkpoint": None}
    return saved


class OnlineLoop:
    """The online loop of agent.md §11 as named pieces: at each episode boundary ``evaluate`` and
    ``checkpoint`` when due, then ``reset``; every agent step ``collect``, then ``update`` when due, then
    ``log``. Everything a resumed run needs is in ``checkpoint``."""

    def __init__(self, run: TrainRun) -> None:
        if run.steps < 1:
            raise ValueError("--steps must be >= 1")
        check_autoencoder_flags(run)
        self.run = run
        chosen = _with_run_flags(preset(run.preset, run.autoencoder), run)
        self.learn, self.loop = chosen.learn, chosen.loop
        device = resolve_device(run.device)
        kwargs = env_kwargs(run)
        self.env = envs.make_env(run.env, **kwargs)
        self.eval_env = envs.make_env(run.env, **kwargs)
        existed = run_path(run).exists()
        self.out = out = run_dir(run)
        try:
            self._start(run, chosen, device)
        except Exception:
            self.env.close()
            self.eval_env.close()
            # a failed start (a bad --savi, say) leaves no run folder behind, unless it already holds work
            # (a pre-training run first) or was the user's own folder before
            if not run.resume and not existed and out.exists():
                kept = [p for p in out.rglob("*") if p.is_file() and p.name != "config.json"]
                if not kept:
                    shutil.rmtree(out)
            raise

    def _start(self, run: TrainRun, chosen: Any, device: torch.device) -> None:
        """Everything of __init__ after the run folder exists: agent, autoencoder, replay, records, progress."""
        from sold_envs.protocol import EpisodeRecorder, RunWriter

        out = self.out
        action_dim = int(np.prod(self.env.action_space.shape))
        random.seed(run.seed)
        torch.manual_seed(run.seed)
        self.agent = agent = SOLDAgent(chosen, action_dim, device)
        agent.attach_env(self.env)  # state slots: refuses envs without a scene state (DMC, Meta-World)
        # R12 / R13: the env's oracle for the scripted and mixed episodes (raises for envs without one)
        self.oracle = None
        if self.loop.seed_policy != "random" or self.loop.scripted_every or self.loop.handoff_every:
            flag = (
                f"--seed-policy {self.loop.seed_policy}"
                if self.loop.seed_policy != "random"
                else "--scripted-every"
                if self.loop.scripted_every
                else "--handoff-every"
            )
            try:
                self.oracle = envs.scripted_policy(self.env)
            except ValueError as error:
                raise ValueError(f"{flag} needs the env's oracle: {error}") from error
        # R20: the oracle sent to a decoy in some of R12's random seed episodes (the SOLD tasks only)
        self.decoy = None
        if self.loop.seed_decoys:
            if not envs.has_scene_state(self.env):
                raise ValueError("--seed-decoys (R20) sends the oracle to another object: it needs a SOLD task")
            self.decoy = envs.DecoyOracle(self.env)
        self.info: dict[str, Any] = {}
        self.seed_kind = "random"  # what plays the current episode's seed steps
        self.oracle_kind: str | None = None  # R13: 'scripted' or 'mixed' where the oracle plays this episode
        self.handoff_left = 0  # R16: steps the oracle still plays before the actor takes this episode over
        self.config = _config(run, chosen)
        self.repeat = int(self.env.unwrapped.action_repeat)
        pretrain_env_steps = 0  # where the checkpoint does not record its data (older ones): unknown, 0
        if not run.resume:
            checkpoint = pretrained_checkpoint(run, out, str(device))
            if checkpoint is not None:
                pretrained = load_autoencoder(agent, checkpoint)
                pretrain_env_steps = data_env_steps(pretrained, self.repeat) or 0
            (out / "config.json").write_text(json.dumps({**self.config, "hardware": hardware()}, indent=2) + "\n")
        self.writer = RunWriter(out)
        episode_len = int(self.env.unwrapped.max_episode_steps)
        loop = self.loop
        # R17 needs oracle steps: R13's or R16's episodes, or R12's scripted seed episode 1 (it starts at step
        # episode_len, so only within more seed steps than one episode)
        seeded = loop.seed_policy != "random" and loop.seed_steps > episode_len
        if chosen.learn.oracle_bc_weight > 0 and not (loop.scripted_every or loop.handoff_every or seeded):
            raise ValueError(
                f"--oracle-bc-weight (R17) imitates the oracle's steps, but none would be played (seed policy "
                f"{loop.seed_policy}, {loop.seed_steps} seed steps of episodes of {episode_len}): add --seed-policy "
                "thirds with more seed steps than one episode, --scripted-every or --handoff-every"
            )
        if loop.actor_pretrain_updates and loop.seed_steps < 2 * episode_len:
            # R18 clones at the first training point (step seed_steps), from the stored episodes only: R12's
            # scripted seed episode 1 is stored when it ends, at step 2 · episode_len
            raise ValueError(
                f"--actor-pretrain (R18) clones the oracle's stored seed episodes, but {loop.seed_steps} seed "
                f"steps end before R12's first scripted one (steps {episode_len}-{2 * episode_len - 1}) is "
                f"stored: give --seed-steps >= {2 * episode_len}"
            )
        slot_shape = None
        if agent.uses_slot_cache:
            num_slots = agent.state_slots.num_slots if agent.state_slots else chosen.savi.num_slots
            slot_shape = (num_slots, agent.dynamics.output.out_features)
        self.replay = ReplayBuffer(
            replay_capacity(self.loop.replay_capacity, run.steps, episode_len),
            tuple(self.env.observation_space.shape),
            action_dim,
            directory=out / "replay" if run.replay_on_disk else None,
            slot_shape=slot_shape,
            oracle_flags=chosen.learn.oracle_bc_weight > 0,  # R17 imitates the steps the oracle played
            advice=self.loop.oracle_advice,  # R23: what the oracle would have done at every step
        )
        self.rng = np.random.default_rng(run.seed)
        self.generator = torch.Generator().manual_seed(run.seed)
        # evals_done only counts: an evaluation's seeds follow its simulator steps (eval_index, in evaluate)
        self.step, self.next_eval, self.evals_done, self.last_eval_step = 0, 0, 0, -1
        self.sums: dict[str, list[float]] = {}  # metric -> [sum, count] since the last log line
        self.last_return, self.pending_report, self.first_reset = None, False, True
        start_env_steps, start_episode = 0, 0
        if run.resume:
            start_env_steps, start_episode = self._restore()
            self._update_budget()
        else:
            self.writer.write_run_info(run_info(run, self.env, self.config, str(device), pretrain_env_steps))
        self.recorder = EpisodeRecorder(
            self.env, self.writer, start_env_steps=start_env_steps, start_episode=start_episode
        )
        self.log_file = MetricsLog(out, tensorboard=run.tensorboard)
        self.episode, self.last_eval, self.need_reset = EpisodeState(), {}, True
        self.bar = tqdm(
            total=run.steps,
            initial=self.step,
            unit="step",
            desc=f"train {run.env}",
            disable=None if run.progress is None else not run.progress,
        )
        self.start_wall, self.start_step = time.time(), self.step

    # ---------------------------------------------------------------- the loop

    def train(self) -> dict[str, Any]:
        try:
            while True:
                if self.need_reset:  # an episode boundary: evaluate and checkpoint here, then reset
                    final = self.step >= self.run.steps
                    if self.step >= self.next_eval or (final and self.last_eval_step != self.step):
                        self.evaluate()
                        self.checkpoint()
                    if final:
                        break
                    self.reset()
                self.collect()
                if self._update_due():
                    self.update()
                if self.step % self.loop.log_every == 0:
                    self.log()
        finally:
            self.close()
        self.writer.finish()
        return self.last_eval

    def close(self) -> None:
        """Release the envs, the metrics log and the progress bar (``train`` does, also when interrupted)."""
        self.bar.close()
        self.log_file.close()
        self.env.close()
        self.eval_env.close()

    def reset(self) -> None:
        """Start a training episode (the run's seed on the first one) and store its first frame."""
        obs, info = self.recorder.reset(seed=self.run.seed if self.first_reset else None)
        self.first_reset, self.need_reset = False, False
        self.info = info
        # R12: seed episode k is of kind k mod 3; R13: after the seeds, the oracle's when its index says so
        role, kind = episode_player(
            self.recorder.episodes,
            self.step,
            self.loop.seed_steps,
            self.loop.seed_policy,
            self.loop.scripted_every,
            self.loop.handoff_every,
            self.loop.seed_decoys,
        )
        self.oracle_kind = kind if role == "oracle" else None
        # R16: the oracle starts the episode, the actor finishes it (one draw from the action stream)
        self.handoff_left = (
            handoff_steps(self.rng, int(self.env.unwrapped.max_episode_steps)) if role == "handoff" else 0
        )
        if role == "seed":
            self.seed_kind = str(kind)
            # R20: a scene with no other object than the target has no decoy; the episode plays random actions
            if kind == "decoy" and not self.decoy.reset(info, self.rng):
                self.seed_kind = "random"
        if self.oracle is not None and (role != "actor" or self.loop.oracle_advice):  # R23 asks it every step
            self.oracle.reset()
        self.episode = self.agent.observe(EpisodeState(), obs, True, info)
        zeros = np.zeros(self.replay.arrays["action"].shape[1], np.float32)
        self.replay.add(obs, zeros, 0.0, True, False, **_cached(self.agent, self.episode), **self._flag(False, zeros))

    def collect(self) -> None:
        """One agent step: during the seed steps a random action (or, with R12, the oracle's in scripted and
        mixed seed episodes), then the actor's sample (or, with R13, the oracle's in its episodes, a uniform
        action where a mixed one draws none); into the replay."""
        # R13's oracle episodes, else the seed steps (R12's kinds where the oracle exists), else the actor
        kind = self.oracle_kind or (self.seed_kind if self.step < self.loop.seed_steps else None)
        if kind is None and self.handoff_left > 0:  # R16: the oracle's first steps of a hand-off episode
            kind, self.handoff_left = "scripted", self.handoff_left - 1
        by_oracle = False  # R17: whether the step's action is exactly the oracle's (scripted, not mixed)
        oracle, advice = self.oracle, None
        if self.loop.oracle_advice:  # R23: ask the oracle once, whoever acts; its episodes use the same answer
            answer = np.asarray(self.oracle(self.info), np.float64)
            space = self.env.action_space
            advice = np.clip(answer, space.low, space.high).astype(np.float32)

            def oracle(_: dict[str, Any]) -> np.ndarray:
                return answer

        if kind is None:
            action = self.agent.act(self.episode, "train")
        else:
            space = self.env.action_space
            action = None
            if kind == "decoy":  # R20: the oracle sent to a decoy; never flagged, so never cloned
                action = np.clip(self.decoy(self.info), space.low, space.high).astype(np.float32)
            elif oracle is not None:  # the oracle's action in scripted and mixed episodes
                action = scripted_action(kind, oracle, self.info, self.rng, space.low, space.high)
                by_oracle = kind == "scripted" and action is not None
            if action is None:
                action = self.rng.uniform(space.low, space.high).astype(np.float32)
        obs, reward, terminated, truncated, info = self.recorder.step(action)
        self.info = info
        self.step += 1
        self.bar.update(1)
        self.need_reset = terminated or truncated
        if self.agent.uses_slot_cache or not self.need_reset:  # the cache needs the last frame's slots too
            self.episode = self.agent.observe(self.episode, obs, False, info)
        cached = _cached(self.agent, self.episode)
        flags = self._flag(by_oracle, advice)
        self.replay.add(obs, action, float(reward), False, self.need_reset, **cached, **flags)
        if self.need_reset:
            self.last_return = self.recorder.last_record.return_

    def _flag(self, by_oracle: bool, advice: np.ndarray | None = None) -> dict[str, Any]:
        """The replay's oracle flag for a step (R17) and the oracle's answer there (R23, zeros at a reset),
        where the buffer keeps them."""
        flags: dict[str, Any] = {"oracle": by_oracle} if "oracle" in self.replay.arrays else {}
        if "advice" in self.replay.arrays:
            flags["advice"] = advice
        return flags

    def _update_due(self) -> bool:
        return (
            self.step >= self.loop.seed_steps
            and self.step % self.loop.train_every == 0
            and self.replay.can_sample(self.learn.seq_len)
        )

    def update(self) -> None:
        """``updates`` SOLD updates on replay windows (plus, the first time, the world-model burst of R4);
        the report PNGs on the first update after an evaluation."""
        burst = self.loop.world_model_updates if self.agent.updates == 0 else 0
        if self.agent.updates == 0 and self.loop.actor_pretrain_updates:
            self.pretrain_actor()
        for _ in range(self.loop.updates + burst):
            window = self.replay.sample(self.learn.batch_size, self.learn.seq_len, self.generator)
            for key, value in self.agent.train_step(window).items():
                total = self.sums.setdefault(key, [0.0, 0])
                total[0] += value
                total[1] += 1
            if self.pending_report:
                # the report samples imagined actions: it draws from a copy of torch's RNG, so that a run that
                # makes an extra report (a resumed run's extra final evaluation) trains on the same stream
                with torch.random.fork_rng(devices=[]):
                    images = self.agent.report(window)
                for name, image in images.items():
                    save_png(image, self.out / "images" / f"{name}_{self.step * self.repeat}.png")
                    self.log_file.image(f"report/{name}", image, self.step)
                self.pending_report = False

    def pretrain_actor(self) -> None:
        """R18: the actor's behaviour-cloning updates at the first training point, with their own Adam (it
        lives for these updates only, all inside one agent step); logs the mean imitation error of the first
        and the last tenth of them (``pretrain/actor_bc_loss_first``, ``_last``) and prints both."""
        loop = self.loop
        optimizer = torch.optim.Adam(self.agent.actor.parameters(), lr=loop.actor_pretrain_lr)
        losses = []
        windows = None
        if loop.actor_pretrain_windows == "oracle":  # R21
            windows = OracleWindows(self.replay, oracle_window_length(self.learn))  # uniformly over its steps
        for _ in range(loop.actor_pretrain_updates):
            if windows is None:
                window = self.replay.sample(loop.actor_pretrain_batch, self.learn.seq_len, self.generator)
            else:
                window = windows.sample(loop.actor_pretrain_batch, self.generator)
            losses.append(self.agent.pretrain_actor(window, optimizer))
        tenth = max(1, len(losses) // 10)
        first, last = float(np.mean(losses[:tenth])), float(np.mean(losses[-tenth:]))
        self.sums["pretrain/actor_bc_loss_first"] = [first, 1]
        self.sums["pretrain/actor_bc_loss_last"] = [last, 1]
        tqdm.write(
            f"R18: {len(losses)} behaviour-cloning updates of the actor, imitation error {first:.3f} -> {last:.3f}"
        )

    def log(self) -> None:
        """Means of the update metrics since the last line (each over the updates that logged it)."""
        values = {k: total / n for k, (total, n) in self.sums.items()}
        values.update(
            {
                "train/buffer_size": float(self.replay.size),
                "train/num_episodes": float(self.recorder.episodes),
                "train/num_steps": float(self.step),
            }
        )
        if self.last_return is not None:
            values["train/episode_return"] = self.last_return
        self.log_file.log(self.step, values, env_steps=self.step * self.repeat)
        self.sums = {}
        rate = (self.step - self.start_step) / max(time.time() - self.start_wall, 1e-9)
        shown = f", eval return {self.last_eval['eval/episode_return']:.2f}" if self.last_eval else ""
        self.bar.set_postfix_str(f"{rate:.1f} steps/s{shown}")

    def evaluate(self) -> None:
        from sold_envs.protocol import eval_index

        # B4: every method numbers an evaluation by its simulator steps, ceil(env_steps / every), so that
        # the seeds of an evaluation (and of a final one off the grid) agree across methods and resumes
        index = eval_index(self.step * self.repeat, self.loop.eval_every * self.repeat)
        self.last_eval = _evaluate(
            self.agent,
            self.eval_env,
            self.loop,
            index,
            self.step,
            self.repeat,
            self.out,
            self.writer,
            self.log_file,
            self.bar,
        )
        self.evals_done, self.last_eval_step = self.evals_done + 1, self.step
        while self.next_eval <= self.step:
            self.next_eval += self.loop.eval_every
        self.pending_report = self.loop.report

    # ---------------------------------------------------------------- state

    def checkpoint(self) -> None:
        save_checkpoint(
            self.out / "checkpoints" / "latest.pt",
            {
                "kind": "train",
                "config": json.loads(json.dumps(self.config)),
                "counters": [self.step, self.next_eval, self.evals_done, self.last_eval_step],
                "loop": [self.last_return, self.pending_report, self.first_reset],
                "sums": {k: list(v) for k, v in self.sums.items()},
                "agent": self.agent.training_state(),
                "replay": self.replay.state_dict(),
                "recorder": [self.recorder.env_steps, self.recorder.episodes],
                "rng": _rng_state(self.rng, self.generator, self.env),
                "logs": {n: (self.out / n).stat().st_size if (self.out / n).exists() else 0 for n in LOGS},
            },
        )

    def _update_budget(self) -> None:
        """A resumed run may have a new --steps: run.json's budget follows it, and its end_time is cleared
        until the run ends again."""
        import dataclasses

        from sold_envs.protocol import config_sha256, read_run

        info = read_run(self.out).info
        budget = self.run.steps * int(self.env.unwrapped.action_repeat)
        if info.budget_env_steps != budget or info.end_time is not None:
            self.writer.write_run_info(
                dataclasses.replace(
                    info,
                    budget_env_steps=budget,
                    config=self.config,
                    config_sha256=config_sha256(self.config),
                    end_time=None,
                )
            )

    def _restore(self) -> tuple[int, int]:
        """Load checkpoints/latest.pt (only --steps may differ) and cut the logs back to it. -> the
        recorder's (env steps, episodes)."""
        path = self.out / "checkpoints" / "latest.pt"
        state = load_checkpoint(path, map_location=self.agent.device)
        saved = _legacy_config(state.get("config", {})) if state.get("kind") == "train" else None
        current = json.loads(json.dumps(self.config))
        differs = (
            None
            if saved is None
            else sorted(
                k
                for k in set(saved) | set(current)
                if k != "steps" and saved.get(k) != current.get(k) and not (k == "pretrain_data" and k not in saved)
            )
        )
        if saved is None or differs:
            hint = ""
            if saved is not None and "autoencoder_init" in differs:
                how = "--from-scratch" if saved["autoencoder_init"] == "scratch" else "--cnn PATH (or neither)"
                hint = f" (its CNN was {saved['autoencoder_init']}: resume with {how})"
            raise CheckpointError(
                f"{path} was written by a different configuration ({differs}); only --steps may change on "
                f"--resume{hint}"
            )
        self.agent.load_training_state(state["agent"])
        self.replay.load_state_dict(state["replay"])  # into a larger buffer when --steps grew
        self.step, self.next_eval, self.evals_done, self.last_eval_step = state["counters"]
        self.last_return, self.pending_report, self.first_reset = state["loop"]
        self.sums = {k: [float(v[0]), int(v[1])] for k, v in state["sums"].items()}
        restore_rng(state["rng"], self.generator)
        self.rng.bit_generator.state = state["rng"]["actions"]
        self.env.unwrapped.np_random.bit_generator.state = state["rng"]["env"]  # as it was before the next reset
        for name, size in state["logs"].items():  # drop what was written after the checkpoint
            if (self.out / name).exists():
                with open(self.out / name, "r+b") as handle:
                    handle.truncate(size)
        return tuple(state["recorder"])


def train(run: TrainRun) -> dict[str, Any]:
    """``sold-agent train``: build the loop (or restore it with --resume) and run it to --steps."""
    return OnlineLoop(run).train()
