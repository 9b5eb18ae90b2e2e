"""metrics.jsonl (one JSON object per event, flushed) and an optional TensorBoard sink."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any


class MetricsLog:
    def __init__(self, run_dir: Path, tensorboard: bool = True) -> None:
        self.path = Path(run_dir) / "metrics.jsonl"
        self._file = open(self.path, "a", encoding="utf-8")  # closed in close()
        self._start = time.time()
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(Path(run_dir) / "tensorboard"))

    def log(self, step: int, values: dict[str, float], **fields: Any) -> None:
        record = {"step": step, "wall_time": round(time.time() - self._start, 3), **fields}
        record.update({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in values.items()})
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        if self._tb is not None:
            for key, value in values.items():
                if isinstance(value, int | float) and not math.isnan(value):
                    self._tb.add_scalar(key, value, step)

    def image(self, tag: str, image: Any, step: int) -> None:
        """image: uint8 (H, W, 3)."""
        if self._tb is not None:
            self._tb.add_image(tag, image, step, dataformats="HWC")

    def close(self) -> None:
        self._file.close()
        if self._tb is not None:
            self._tb.close()


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    path = Path(run_dir) / "metrics.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def cut_metrics(run_dir: Path, step: int) -> int:
    """Drop the records after ``step`` from metrics.jsonl (rewritten atomically): a run resumed from its
    checkpoint at ``step`` logs those steps again. -> how many records were dropped."""
    path = Path(run_dir) / "metrics.jsonl"
    if not path.exists():
        return 0
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    kept = []
    for number, line in enumerate(lines):
        try:
            record_step = json.loads(line)["step"]
        except (ValueError, KeyError, TypeError):
            if number == len(lines) - 1:  # a line cut short when the process was killed: dropped
                continue
            raise ValueError(f"{path}: line {number + 1} is not a metrics record") from None
        if record_step <= step:
            kept.append(line)
    if len(kept) < len(lines):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("".join(line + "\n" for line in kept))
        os.replace(tmp, path)
    return len(lines) - len(kept)
