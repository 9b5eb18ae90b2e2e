"""A SheepRL checkpoint callback that also evaluates every checkpoint into ``evals.jsonl``.

It replaces SheepRL's ``CheckpointCallback`` in ``fabric.callbacks`` (configs/exp/*.yaml): it saves the
checkpoint as SheepRL does, then plays the protocol's evaluation episodes with the checkpoint's weights
(``evaluation.evaluate_state``), so evaluation follows the training every ``checkpoint.every`` policy
steps without keeping every checkpoint on disk.
"""

from __future__ import annotations

from typing import Any

from sheeprl.utils.callback import CheckpointCallback


class EvalCheckpointCallback(CheckpointCallback):
    def __init__(
        self,
        run_dir: str | None,
        n_episodes: int,
        keep_last: int | None = None,
        memmap_buffer: str = "reference",
    ) -> None:
        super().__init__(keep_last=keep_last, memmap_buffer=memmap_buffer)
        if n_episodes < 1:
            raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
        self.run_dir, self.n_episodes = run_dir, n_episodes

    def on_checkpoint_coupled(self, fabric: Any, ckpt_path: str, state: dict[str, Any], replay_buffer=None) -> None:
        super().on_checkpoint_coupled(fabric, ckpt_path, state, replay_buffer)
        if self.run_dir is None or not fabric.is_global_zero:
            return
        from baselines.dreamerv3.evaluation import checkpoint_policy_step, evaluate_state, load_run_config
        from sold_envs.protocol import RunWriter, relative_path

        cfg = load_run_config(ckpt_path)
        name = relative_path(ckpt_path, self.run_dir)  # run folders stay movable
        record = evaluate_state(fabric, cfg, state, checkpoint_policy_step(ckpt_path), self.n_episodes, name)
        RunWriter(self.run_dir).eval(record)
        rate = "-" if record.success_rate is None else f"{record.success_rate:.2f}"
        fabric.print(f"eval @ {record.env_steps} env steps: return {record.return_mean:.2f}, success {rate}")
