"""Split checkpoints: a pre-training checkpoint stored as small parts resumes exactly, and a damaged or
incomplete set of parts is refused, never loaded as something else."""

from __future__ import annotations

import json
import shutil

import pytest
from test_pretrain import assert_same_state, debug_run

from sold_agent.cli import main
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint, parts_manifest, split_checkpoint
from sold_agent.train.pretrain import pretrain


def test_a_run_resumed_from_parts_alone_equals_the_straight_run(tiny_data, tmp_path):
    straight = tmp_path / "straight"
    pretrain(debug_run(tiny_data, straight, steps=4))
    first = tmp_path / "first"
    pretrain(debug_run(tiny_data, first, steps=2))
    latest = first / "checkpoints" / "latest.pt"
    size = latest.stat().st_size
    files = split_checkpoint(latest, part_bytes=size // 3 + 1)
    parts = [f for f in files if ".part-" in f.name]
    assert len(parts) == 3 and all(f.stat().st_size <= size // 3 + 1 for f in parts)
    assert sum(f.stat().st_size for f in parts) == size

    # what a repository would hold: the parts and the manifest, no whole checkpoint
    committed = tmp_path / "committed"
    shutil.copytree(first, committed, ignore=shutil.ignore_patterns("*.pt"))
    assert not (committed / "checkpoints" / "latest.pt").exists()
    assert_same_state(load_checkpoint(committed / "checkpoints" / "latest.pt"), load_checkpoint(latest))
    pretrain(debug_run(tiny_data, committed, steps=4, resume=True))
    assert_same_state(
        load_checkpoint(committed / "checkpoints" / "latest.pt"),
        load_checkpoint(straight / "checkpoints" / "latest.pt"),
    )


@pytest.fixture(scope="module")
def two_steps(tiny_data, tmp_path_factory):
    """The latest.pt of a 2-step debug pre-training."""
    run = tmp_path_factory.mktemp("split") / "run"
    pretrain(debug_run(tiny_data, run, steps=2))
    return run / "checkpoints" / "latest.pt"


def test_a_missing_or_altered_part_is_refused(two_steps, tmp_path):
    latest = two_steps
    split_checkpoint(latest, part_bytes=latest.stat().st_size // 2 + 1, out=tmp_path / "split" / "latest.pt")
    split = tmp_path / "split" / "latest.pt"
    assert load_checkpoint(split)["step"] == 2

    part = tmp_path / "split" / "latest.pt.part-001"
    data = bytearray(part.read_bytes())
    data[100] ^= 0xFF
    part.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="do not match"):
        load_checkpoint(split)
    part.unlink()
    with pytest.raises(CheckpointError, match=r"parts latest.pt.part-001 are missing"):
        load_checkpoint(split)
    parts_manifest(split).write_text("{not json")
    with pytest.raises(CheckpointError, match="not a readable parts manifest"):
        load_checkpoint(split)


def test_the_command_splits_and_refuses_a_corrupt_checkpoint(two_steps, tmp_path, capsys):
    latest = tmp_path / "latest.pt"
    shutil.copy(two_steps, latest)
    capsys.readouterr()
    main(["split-checkpoint", str(latest), "--part-mb", str(latest.stat().st_size / 2**20 / 2)])
    written = json.loads(capsys.readouterr().out)
    assert [p.rsplit("/", 1)[1] for p in written["files"]] == [
        "latest.pt.part-000",
        "latest.pt.part-001",
        "latest.pt.parts.json",
    ]
    assert sum(written["bytes"][:2]) == latest.stat().st_size

    broken = tmp_path / "broken.pt"
    broken.write_bytes(latest.read_bytes()[:1000])
    with pytest.raises(SystemExit) as exit_info:
        main(["split-checkpoint", str(broken)])
    assert exit_info.value.code == 2
    assert "corrupt or truncated" in capsys.readouterr().err
    assert not list(tmp_path.glob("broken.pt.part-*"))


def test_parts_follow_every_later_save_and_a_stale_pair_is_refused(two_steps, tmp_path):
    from sold_agent.train.checkpoint import save_checkpoint

    latest = tmp_path / "latest.pt"
    shutil.copy(two_steps, latest)
    split_checkpoint(latest, part_bytes=latest.stat().st_size // 2 + 1)
    state = load_checkpoint(latest)
    state["step"] = 99  # a later save, as a resumed run makes it
    save_checkpoint(latest, {k: v for k, v in state.items() if k != "format"})
    whole = latest.read_bytes()
    latest.unlink()
    assert load_checkpoint(latest)["step"] == 99  # the parts were rewritten with the whole file
    latest.write_bytes(whole[:-1] + bytes([whole[-1] ^ 1]))  # a whole file that differs from its parts
    with pytest.raises(CheckpointError, match="hold different checkpoints"):
        load_checkpoint(latest)
    with pytest.raises(FileExistsError, match="would be hidden"):
        split_checkpoint(two_steps, out=latest)
