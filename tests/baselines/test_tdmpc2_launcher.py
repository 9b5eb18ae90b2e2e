"""The TD-MPC2 launcher against a fake upstream tree (baselines.md §3.5.2); no clone, no CUDA, no torch.

The fake tree is our own minimal code with upstream's module names and call pattern: ``envs.make_env``
tries a chain of factories (each raises ValueError for tasks it does not know), wraps the result in
``envs.wrappers.tensor.TensorWrapper`` (a plain Gymnasium wrapper without ``max_episode_steps``) and
writes cfg fields from it; ``trainer.online_trainer.OnlineTrainer`` evaluates between episodes on the
training env and logs through ``common.logger.Logger.log``; as upstream's, ``Logger`` sets
``cfg.save_agent`` to false without wandb and ``finish(agent)`` saves ``final.pt`` into the clone if asked;
``train.py`` wires them up under ``if __name__ == "__main__"`` and reports what it saw to ``report.json``.
"""

import contextlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from baselines.tdmpc2 import launch, patches, upstream_commit
from baselines.tdmpc2.adapter import EvalEpisode, TaskConfigError
from baselines.tdmpc2.clone import CloneError, head_commit
from baselines.tdmpc2.session import Session, TierError, resolve_tier
from sold_envs.protocol import RunWriter, eval_episode_seed, eval_index, read_run

REPO = Path(__file__).resolve().parents[2]
REACH_ID = "SOLD/ReachSpecific-v0"
TASK = f"task=ours-{REACH_ID}"
FAST = '{"fast_render": true}'

FAKE_TREE = {
    "envs/__init__.py": """
        from envs.toy import make_env as make_toy_env
        from envs.wrappers.tensor import TensorWrapper

        def make_env(cfg):
            env = None
            for factory in (make_toy_env,):
                try:
                    env = factory(cfg)
                except ValueError:
                    pass
            if env is None:
                raise ValueError(f"Failed to make environment {cfg.task!r}")
            env = TensorWrapper(env)
            cfg.obs_shape = {cfg.get("obs", "state"): env.observation_space.shape}
            cfg.action_dim = env.action_space.shape[0]
            cfg.episode_length = env.max_episode_steps  # read through the wrapper, as upstream does
            cfg.seed_steps = max(1000, 5 * cfg.episode_length)
            return env
    """,
    "envs/toy.py": """
        import gymnasium as gym
        import numpy as np

        class Toy(gym.Env):
            observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
            action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

            def reset(self):
                self.t = 0
                return np.zeros(3, np.float32)

            def step(self, action):
                self.t += 1
                return np.zeros(3, np.float32), 1.0, self.t >= 10, {}

        class Limit(gym.Wrapper):
            max_episode_steps = 10

            def reset(self, **kwargs):
                return self.env.reset(**kwargs)

        def make_env(cfg):
            if cfg.task != "toy-task":
                raise ValueError("Unknown task:", cfg.task)
            return Limit(Toy())
    """,
    "envs/wrappers/__init__.py": "",
    "envs/wrappers/tensor.py": """
        from collections import defaultdict

        import gymnasium as gym
        import numpy as np

        class TensorWrapper(gym.Wrapper):
            def rand_act(self):
                return self.action_space.sample().astype(np.float32)

            def reset(self, task_idx=None):
                return np.asarray(self.env.reset())

            def step(self, action):
                obs, reward, done, info = self.env.step(np.asarray(action, np.float32))
                info = defaultdict(float, info)
                info["success"] = float(info["success"])
                info["terminated"] = float(info["terminated"])
                return np.asarray(obs), np.float32(reward), done, info
    """,
    "common/__init__.py": "",
    "common/logger.py": """
        from pathlib import Path

        class Logger:
            def __init__(self, cfg):
                self.records = []
                self._save_agent = cfg.get("save_agent", True)
                if not cfg.enable_wandb:
                    cfg.save_agent = False

            def log(self, d, category="train"):
                assert category in ("train", "eval", "pretrain")
                self.records.append((category, dict(d)))

            def finish(self, agent=None):
                if self._save_agent and agent:
                    agent.save(Path(__file__).parents[1] / "final.pt")
    """,
    "tdmpc2.py": """
        import numpy as np

        class TDMPC2:
            def __init__(self, cfg):
                self.action_dim = cfg.action_dim  # needs make_env to have run first

            def act(self, obs, t0=False, eval_mode=False):
                return np.full(self.action_dim, 0.5, np.float32)

            def save(self, fp):
                with open(fp, "w") as f:
                    f.write("weights")
    """,
    "trainer/__init__.py": "",
    "trainer/online_trainer.py": """
        import numpy as np

        class OnlineTrainer:
            def __init__(self, cfg, env, agent, buffer, logger):
                self.cfg, self.env, self.agent, self.logger = cfg, env, agent, logger

            def eval(self):
                rewards, successes = [], []
                for _ in range(self.cfg.eval_episodes):
                    obs, done, total = self.env.reset(), False, 0.0
                    while not done:
                        obs, reward, done, info = self.env.step(self.agent.act(obs, eval_mode=True))
                        total += float(reward)
                    rewards.append(total)
                    successes.append(info["success"])
                return dict(episode_reward=np.mean(rewards), episode_success=np.mean(successes))

            def train(self):
                step, done, eval_due, length = 0, True, False, 0
                while step <= self.cfg.steps:
                    if step % self.cfg.eval_freq == 0:
                        eval_due = True
                    if done:
                        if eval_due:
                            self.logger.log(dict(self.eval(), step=step), "eval")
                            eval_due = False
                        if step > 0:
                            if info["terminated"] and not self.cfg.episodic:
                                raise ValueError("Termination detected but you are not in episodic mode.")
                            self.logger.log(dict(step=step, episode_reward=total, episode_length=length), "train")
                        obs, total, length = self.env.reset(), 0.0, 1
                    action = self.env.rand_act() if step < self.cfg.seed_steps else self.agent.act(obs)
                    obs, reward, done, info = self.env.step(action)
                    total, length, step = total + float(reward), length + 1, step + 1
                self.logger.finish(self.agent)
    """,
    "train.py": """
        import json
        import os
        import sys
        from pathlib import Path

        from common.logger import Logger
        from envs import make_env
        from tdmpc2 import TDMPC2
        from trainer.online_trainer import OnlineTrainer

        class Config:
            def __init__(self, **fields):
                self.__dict__.update(fields)

            def get(self, key, default=None):
                return getattr(self, key, default)

        def parse(argv):
            fields = dict(task="dog-run", obs="state", episodic=False, steps=100, eval_freq=50, eval_episodes=2,
                          seed=1, model_size=5, enable_wandb=True, multitask=False)
            for item in argv:
                key, value = item.split("=", 1)
                fields[key] = {"true": True, "false": False}.get(value, int(value) if value.isdigit() else value)
            return Config(**fields)

        def train():
            cfg = parse(sys.argv[1:])
            env = make_env(cfg)
            logger = Logger(cfg)
            trainer = OnlineTrainer(cfg=cfg, env=env, agent=TDMPC2(cfg), buffer=None, logger=logger)
            trainer.train()
            report = dict(
                name=__name__, cwd=os.getcwd(), env=type(env.env).__name__, max_episode_steps=env.max_episode_steps,
                obs_shape={k: list(v) for k, v in cfg.obs_shape.items()}, action_dim=cfg.action_dim,
                episode_length=cfg.episode_length, seed_steps=cfg.seed_steps, logged=[c for c, _ in logger.records],
            )
            Path(__file__).with_name("report.json").write_text(json.dumps(report))

        if __name__ == "__main__":
            train()
    """,
}


@pytest.fixture
def clone(tmp_path):
    """A fake clone at the pinned commit; the process state the launcher touches is restored after."""
    root = tmp_path / "tdmpc2-clone"
    for name, source in FAKE_TREE.items():
        path = root / "tdmpc2" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source).lstrip())
    (root / ".git").mkdir()
    (root / ".git" / "HEAD").write_text(upstream_commit() + "\n")  # a detached checkout
    saved_path, saved_cwd = list(sys.path), os.getcwd()
    yield root
    sys.path[:] = saved_path
    os.chdir(saved_cwd)
    patches.forget_upstream_modules()


def run(clone, out, *overrides, extra=()):
    """``launch.main`` without the CUDA check; ``model_size=5`` (the paper tier) unless a tier or size is given."""
    if "--preset" not in extra and not any(o.startswith("model_size=") for o in overrides):
        overrides = (*overrides, "model_size=5")
    args = ["--tdmpc2-dir", str(clone), "--env-kwargs", FAST, "--skip-cuda-check", *extra, *overrides]
    return launch.main(args if out is None else ["--out", str(out), *args])


def report(clone):
    return json.loads((clone / "tdmpc2" / "report.json").read_text())


def test_ours_task_runs_train_py_as_main_through_our_adapter(clone, tmp_path):
    assert run(clone, tmp_path / "run", TASK, "obs=rgb", "seed=3", "steps=100", "eval_freq=50") == 0
    seen = report(clone)
    assert seen["name"] == "__main__" and Path(seen["cwd"]) == clone / "tdmpc2"
    assert seen["env"] == "TdMpc2Env"  # the patched chain gave our adapter, in upstream's TensorWrapper
    assert seen["obs_shape"] == {"rgb": [9, 64, 64]} and seen["action_dim"] == 4
    assert seen["episode_length"] == seen["max_episode_steps"] == 25  # through TensorWrapper, on gymnasium 1.x
    assert seen["seed_steps"] == 1000  # upstream's max(1000, 5 x episode length)
    assert seen["logged"] == ["eval", "train", "eval", "train", "train", "eval", "train"]


def test_run_directory_holds_episodes_and_evals_in_our_schema(clone, tmp_path):
    out = tmp_path / "run"
    run(clone, out, TASK, "obs=rgb", "seed=3", "steps=100", "eval_freq=50", "eval_episodes=2", "model_size=5")
    result = read_run(out)  # validates every file
    info = result.info
    assert (info.method, info.method_version, info.env_id, info.seed) == ("tdmpc2", upstream_commit(), REACH_ID, 3)
    assert info.budget_env_steps == 200 and info.action_repeat == 2 and info.episode_length == 25
    assert info.eval_protocol.every_env_steps == 100 and info.eval_protocol.n_episodes == 2
    assert info.preset == "paper" and info.end_time is not None and info.device.startswith("cpu")
    assert info.config["model_size"] == 5  # the tier is the label, the size stays in the config
    assert info.config["steps"] == 100 and info.config["launcher"]["env_kwargs"] == {"fast_render": True}
    if shutil.which("git"):
        assert info.git_sha and len(info.git_sha.split("+")[0]) == 40  # our repo's commit
    # 101 agent steps (upstream's loop runs steps + 1): four whole training episodes, evaluations excluded
    assert [e.env_steps for e in result.episodes] == [50, 100, 150, 200]
    assert [e.episode for e in result.episodes] == [0, 1, 2, 3]
    assert [e.env_steps for e in result.evals] == [0, 100, 200]  # keyed by training simulator steps
    assert all(e.n_episodes == 2 and len(e.successes_final) == 2 for e in result.evals)
    # every Logger.log record is mirrored; upstream's eval mean equals the mean of our per-episode returns
    mirrored = [json.loads(line) for line in (out / "tdmpc2_log.jsonl").read_text().splitlines()]
    assert [m["category"] for m in mirrored] == report(clone)["logged"]
    evals = [m for m in mirrored if m["category"] == "eval"]
    assert [m["env_steps"] for m in evals] == [0, 100, 200]
    assert [m["episode_reward"] for m in evals] == pytest.approx([e.return_mean for e in result.evals])
    # the budget (200) is on the eval grid and upstream evaluated there: no final evaluation of ours
    # the agent is saved at every evaluation (the newest 2 kept) and at the end, with wandb or without
    assert [e.checkpoint for e in result.evals] == [f"checkpoints/env_steps_{k}.pt" for k in (0, 100, 200)]
    kept = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert kept == ["env_steps_100.pt", "env_steps_200.pt", "final.pt"]


def test_other_tasks_stay_with_the_original_chain(clone, tmp_path):
    assert run(clone, tmp_path / "run", "task=toy-task", "steps=20", "eval_freq=10", "eval_episodes=1") == 0
    seen = report(clone)
    assert seen["env"] == "Limit" and seen["episode_length"] == 10  # upstream's own factory, patched wrapper
    assert not (tmp_path / "run").exists()  # nothing of ours is recorded for upstream's tasks
    with pytest.raises(ValueError, match="Failed to make environment"):
        run(clone, None, "task=no-such-task")


def test_seed_steps_shorter_than_an_episode_are_refused_before_any_record(clone, tmp_path):
    with pytest.raises(TaskConfigError, match="seed-steps"):  # §3.2 fact 6: the first update needs an episode
        run(clone, tmp_path / "run", TASK, "obs=rgb", "steps=30", extra=["--seed-steps", "24"])
    assert not (tmp_path / "run").exists()


def test_tensor_wrapper_needs_the_max_episode_steps_patch_on_gymnasium_1(clone):
    sys.path.insert(0, str(clone / "tdmpc2"))
    patches.forget_upstream_modules()
    from envs.wrappers.tensor import TensorWrapper

    inner = gymnasium.make(REACH_ID, fast_render=True)
    with pytest.raises(AttributeError):
        TensorWrapper(inner).max_episode_steps  # noqa: B018  (no __getattr__ forwarding in gymnasium 1.x)
    patches.patch_tensor_wrapper(TensorWrapper)
    assert TensorWrapper(inner).max_episode_steps == 25


def test_wrong_commit_is_refused_unless_allowed(clone, tmp_path):
    other = "0123456789abcdef0123456789abcdef01234567"
    (clone / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (clone / ".git" / "refs" / "heads").mkdir(parents=True)
    (clone / ".git" / "refs" / "heads" / "main").write_text(other + "\n")
    assert head_commit(clone) == other
    with pytest.raises(CloneError) as error:
        run(clone, tmp_path / "run", TASK, "obs=rgb", "steps=30")
    assert other in str(error.value) and upstream_commit() in str(error.value)
    assert not (clone / "tdmpc2" / "report.json").exists() and not (tmp_path / "run").exists()
    run(clone, tmp_path / "run", TASK, "obs=rgb", "steps=30", "eval_freq=25", extra=["--allow-other-commit"])
    assert read_run(tmp_path / "run").info.method_version == other


def test_cli_default_run_dir_and_refusal_to_overwrite(clone, tmp_path):
    command = [sys.executable, "-m", "baselines.tdmpc2.launch", "--tdmpc2-dir", str(clone), "--env-kwargs", FAST]
    command += ["--seed-steps", "30", "--skip-cuda-check", TASK, "obs=rgb", "seed=2", "steps=50", "eval_freq=25"]
    command += ["model_size=5", "enable_wandb=false"]
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    result = read_run(tmp_path / "runs" / "tdmpc2" / "SOLD-ReachSpecific-v0" / "seed2")
    assert [e.env_steps for e in result.episodes] == [50, 100] and len(result.evals) == 3
    assert result.info.config["seed_steps"] == 30 and report(clone)["seed_steps"] == 30
    again = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode != 0 and "already holds a run" in again.stderr


def test_evaluations_leave_the_training_stream_alone(clone, tmp_path):
    """Upstream evaluates on its training env; ours evaluates on a copy, so training episodes do not change."""
    run(clone, tmp_path / "a", TASK, "obs=rgb", "seed=7", "steps=50", "eval_freq=25", "eval_episodes=1")
    run(clone, tmp_path / "b", TASK, "obs=rgb", "seed=7", "steps=50", "eval_freq=1000", "eval_episodes=1")
    a, b = read_run(tmp_path / "a"), read_run(tmp_path / "b")
    assert len(a.evals) == 3  # 'a' also evaluates before its second episode
    assert [e.env_steps for e in b.evals] == [0, 100]  # 'b': at step 0, then ours at the budget, after training
    assert [e.return_ for e in a.episodes] == [e.return_ for e in b.episodes]


def test_budget_off_the_eval_grid_ends_with_a_final_evaluation_and_checkpoints_without_wandb(clone, tmp_path):
    """steps=60, eval_freq=25: upstream evaluates at 0, 25, 50 agent steps; ours adds one at the budget (60)."""
    out = tmp_path / "run"
    overrides = ["seed=1", "steps=60", "eval_freq=25", "eval_episodes=1", "enable_wandb=false", "save_agent=false"]
    run(clone, out, TASK, "obs=rgb", *overrides)
    result = read_run(out)
    assert result.info.budget_env_steps == 120 and result.info.eval_protocol.every_env_steps == 50
    assert [e.env_steps for e in result.evals] == [0, 50, 100, 120]
    # the final evaluation plays the episodes of index eval_index(120, 50) = 3, as every method's would
    env = gymnasium.make(REACH_ID, fast_render=True)
    env.reset(seed=eval_episode_seed(eval_index(120, 50), 0))
    expected = sum(float(env.step(np.full(4, 0.5, np.float32))[1]) for _ in range(25))  # the fake agent's action
    assert result.evals[-1].returns == pytest.approx([expected])
    assert result.evals[2].returns != pytest.approx([expected])  # index 2's episode is another one
    # upstream's logs get the final evaluation too; the training episodes are untouched by it
    mirrored = [json.loads(line) for line in (out / "tdmpc2_log.jsonl").read_text().splitlines()]
    assert [m["category"] for m in mirrored].count("eval") == 4
    assert [e.env_steps for e in result.episodes] == [50, 100]
    # upstream saves nothing with save_agent=false (nor periodically ever); ours saves, into the run folder
    assert not (clone / "final.pt").exists()
    kept = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert kept == ["env_steps_100.pt", "env_steps_120.pt", "final.pt"]
    assert result.evals[-1].checkpoint == "checkpoints/env_steps_120.pt"


class CountingEnv:
    """The two things ``Session.evaluate`` asks of the adapter: training steps so far, and ``evaluating``."""

    def __init__(self) -> None:
        self.train_env_steps, self.indices = 0, []

    @contextlib.contextmanager
    def evaluating(self, index, *, final=False):
        self.indices.append((index, final))
        yield [EvalEpisode(return_=1.0, length=25, success_final=True, success_any=True)]


class LoopOnlyTrainer:
    """Upstream's ``OnlineTrainer.train`` control flow (pinned commit), without an env or an agent's work.

    ``step % eval_freq == 0`` makes an evaluation due; it runs at the next episode end; the loop runs
    ``steps + 1`` agent steps and ends with ``logger.finish(agent)``.
    """

    def __init__(self, env, steps, eval_freq, episode_length, repeat=2):
        self.env, self.steps, self.eval_freq, self.length, self.repeat = env, steps, eval_freq, episode_length, repeat
        self.agent, self.logger = SavingAgent(), QuietLogger()

    def eval(self):
        return {"episode_reward": 1.0}

    def train(self):
        step, done, eval_next, played = 0, True, False, 0
        while step <= self.steps:
            if step % self.eval_freq == 0:
                eval_next = True
            if done:
                if eval_next:
                    self.logger.log(self.eval(), "eval")
                    eval_next = False
                played = 0
            self.env.train_env_steps += self.repeat
            played, step = played + 1, step + 1
            done = played == self.length
        self.logger.finish(self.agent)


class SavingAgent:
    def save(self, fp):
        Path(fp).write_text("weights")


class QuietLogger:
    def log(self, d, category="train"):
        pass

    def finish(self, agent=None):
        pass


def test_a_1m_step_budget_evaluates_at_999k_then_at_1m_with_indices_333_and_334(tmp_path):
    """The paper's budget, 500,000 agent steps = 1,000,000 simulator steps, with eval_freq 1,500 (3,000 steps).

    Upstream alone evaluates last at 999,000 (index 333). The patched trainer and logger add the final
    evaluation at 1,000,000, numbered eval_index(1,000,000) = 334 as in every method.
    """
    env = CountingEnv()
    session = Session(commit="x", out=tmp_path, launch_cwd=tmp_path, overrides=[], preset="paper")
    session.env, session.writer = env, RunWriter(tmp_path)
    session.every_env_steps, session.budget_env_steps = 3_000, 1_000_000

    class Trainer(LoopOnlyTrainer):  # subclasses, so the patches stay in this test
        pass

    class Logger(QuietLogger):
        pass

    patches.patch_trainer(Trainer, session)
    patches.patch_logger(Logger, session)
    trainer = Trainer(env, steps=500_000, eval_freq=1_500, episode_length=25)
    trainer.logger = Logger()
    trainer.train()

    steps = [json.loads(line)["env_steps"] for line in (tmp_path / "evals.jsonl").read_text().splitlines()]
    assert steps == [3_000 * k for k in range(334)] + [1_000_000]  # 0, 3,000, ..., 999,000, then the budget
    assert [i for i, _ in env.indices] == [eval_index(s) for s in steps] == list(range(335))
    assert env.indices[-2:] == [(333, False), (334, True)]
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "env_steps_1000000.pt", "env_steps_999000.pt", "final.pt"
    ]  # fmt: skip


def test_an_on_grid_budget_gets_no_second_final_evaluation(tmp_path):
    env = CountingEnv()
    session = Session(commit="x", out=tmp_path, launch_cwd=tmp_path, overrides=[], preset="paper")
    session.env, session.writer = env, RunWriter(tmp_path)
    session.every_env_steps, session.budget_env_steps = 3_000, 300_000
    trainer = LoopOnlyTrainer(env, steps=150_000, eval_freq=1_500, episode_length=25)
    session.trainer = trainer
    for k in range(101):  # upstream's own evaluations, the last at the budget
        env.train_env_steps = 3_000 * k
        session.evaluate(trainer, LoopOnlyTrainer.eval)
    session.finish_training(QuietLogger(), trainer.agent)
    assert [i for i, _ in env.indices] == list(range(101)) and not any(final for _, final in env.indices)
    assert (tmp_path / "checkpoints" / "final.pt").exists()


def test_a_late_evaluation_is_numbered_by_the_grid_point_that_made_it_due(tmp_path):
    """eval_freq 1,000 with 300-step episodes: the evaluation due at 1,000 agent steps runs at 1,200."""
    env = CountingEnv()
    session = Session(commit="x", out=tmp_path, launch_cwd=tmp_path, overrides=[], preset="small")
    session.env, session.writer = env, RunWriter(tmp_path)
    session.every_env_steps, session.budget_env_steps = 2_000, 6_000
    trainer = LoopOnlyTrainer(env, steps=3_000, eval_freq=1_000, episode_length=300)
    session.trainer = trainer
    for env_steps in (0, 2_400, 4_200, 6_000):
        env.train_env_steps = env_steps
        session.evaluate(trainer, LoopOnlyTrainer.eval)
    assert [i for i, _ in env.indices] == [0, 1, 2, 3]


def test_tiers_paper_for_the_5m_model_and_named_smaller_tiers():
    assert resolve_tier(None, 5) == resolve_tier(None, "5") == resolve_tier("paper", 5) == "paper"
    assert resolve_tier("small", 5) == "small" and resolve_tier("smoke", 1) == "smoke"
    with pytest.raises(TierError, match="unknown tier 'model_size=5'"):
        resolve_tier("model_size=5", 5)
    with pytest.raises(TierError, match="paper's configuration, model_size=5"):
        resolve_tier("paper", 1)
    with pytest.raises(TierError, match="cannot tell the tier"):
        resolve_tier(None, None)
    with pytest.raises(TierError, match="cannot tell the tier"):
        resolve_tier(None, 1)


def test_launcher_refuses_unknown_or_wrong_tiers_before_anything_runs(clone, tmp_path, capsys):
    for extra, overrides, message in (
        (["--preset", "12m"], ["model_size=5"], "invalid choice: '12m'"),
        (["--preset", "paper"], ["model_size=1"], "paper's configuration"),
        ([], [], "cannot tell the tier"),
    ):
        with pytest.raises(SystemExit) as error:
            launch.main(["--tdmpc2-dir", str(clone), "--out", str(tmp_path / "run"), *extra, TASK, *overrides])
        assert error.value.code == 2 and message in capsys.readouterr().err
    assert not (clone / "tdmpc2" / "report.json").exists() and not (tmp_path / "run").exists()
    run(clone, tmp_path / "run", TASK, "obs=rgb", "steps=30", "eval_freq=25", extra=["--preset", "smoke"])
    assert read_run(tmp_path / "run").info.preset == "smoke"


def test_no_cuda_stops_before_hydra_with_a_message_naming_cuda(clone, tmp_path, monkeypatch):
    monkeypatch.setattr(launch, "cuda_status", lambda: "torch 2.13.0+cpu is a CPU-only build")
    with pytest.raises(launch.CudaError) as error:
        launch.main(["--tdmpc2-dir", str(clone), "--out", str(tmp_path / "run"), TASK, "obs=rgb", "model_size=5"])
    message = str(error.value)
    assert "needs an NVIDIA GPU with CUDA" in message and "CPU-only build" in message and "README" in message
    assert not (clone / "tdmpc2" / "report.json").exists() and not (tmp_path / "run").exists()


def test_cuda_status_names_the_reason_on_a_machine_without_cuda():
    torch = pytest.importorskip("torch")
    if torch.cuda.is_available():
        assert launch.cuda_status() is None
        return
    assert launch.cuda_status().startswith("torch ")
    with pytest.raises(launch.CudaError, match="needs an NVIDIA GPU with CUDA"):
        launch.require_cuda()


def test_a_clone_without_a_patch_point_is_refused_by_name(clone, tmp_path):
    assert patches.missing_patch_points(clone / "tdmpc2") == []  # the fake tree has what the real one has
    trainer = clone / "tdmpc2" / "tdmpc2.py"
    trainer.write_text(trainer.read_text().replace("def save(self, fp):", "def store(self, fp):"))
    logger = clone / "tdmpc2" / "common" / "logger.py"
    logger.unlink()
    with pytest.raises(patches.UpstreamMismatch) as error:
        run(clone, tmp_path / "run", TASK, "obs=rgb", "steps=30")
    assert "tdmpc2.py: no TDMPC2.save" in str(error.value) and "common/logger.py: no such file" in str(error.value)
    assert not (tmp_path / "run").exists()
