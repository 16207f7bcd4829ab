"""Checkpoint files: safe loading, checksums, completeness, atomic replacement, a full disk."""
import os
from pathlib import Path

import pytest
import torch

from hardening_support import Payload, mounted_tmpfs, sigkill_mid_checkpoint
from utils.checkpoint import (MANIFEST, CheckpointError, CheckpointWriteError, find_checkpoint, load_state_dicts,
                              read_checkpoint_config, save_state_dicts, write_checkpoint_dir, write_manifest)


def test_a_pickled_payload_is_refused_and_never_runs(tmp_path):
    marker = tmp_path / "payload_ran"
    evil = tmp_path / "learner.pt"
    torch.save({"agent": {"w": torch.zeros(2)}, "x": Payload(marker)}, evil)
    torch.load(tmp_path / "learner.pt", weights_only=False)  # the payload is real: an unsafe load runs it
    assert marker.exists()
    marker.unlink()
    with pytest.raises(CheckpointError, match=f"refused checkpoint {evil}: it holds pickled objects"):
        load_state_dicts(evil, {})
    assert not marker.exists()


def test_flipped_bytes_are_caught_by_the_checksum(tmp_path):
    net = torch.nn.Linear(64, 64)
    path = write_checkpoint_dir(tmp_path, 100, lambda d: save_state_dicts({"agent": net.state_dict()}, d / "learner.pt"),
                                keep=0)
    load_state_dicts(path / "learner.pt", {"agent": net})
    data = bytearray((path / "learner.pt").read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside the weight tensor: torch would load it without a complaint
    (path / "learner.pt").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=f"checkpoint file {path / 'learner.pt'} is corrupt: its sha256 differs"):
        load_state_dicts(path / "learner.pt", {"agent": net})


def write_files(directory: Path, *names: str) -> None:
    for name in names:
        (directory / name).write_bytes(name.encode())


def test_a_run_directory_resolves_to_the_newest_complete_checkpoint(tmp_path):
    write_checkpoint_dir(tmp_path, 100, lambda d: write_files(d, "learner.pt", "state.pt"), keep=0)
    write_checkpoint_dir(tmp_path, 300, lambda d: write_files(d, "learner.pt", "state.pt"), keep=0)
    (tmp_path / "300" / "learner.pt").unlink()  # deleted by hand
    (tmp_path / "200").mkdir()  # a save cut short before its manifest
    write_files(tmp_path / "200", "learner.pt")
    assert find_checkpoint(tmp_path) == (tmp_path / "100").resolve()
    with pytest.raises(CheckpointError, match=r"checkpoint .*/300 is incomplete: learner.pt missing"):
        find_checkpoint(tmp_path / "300")
    with pytest.raises(CheckpointError, match=rf"/200 is incomplete: no {MANIFEST}"):
        find_checkpoint(tmp_path / "200")
    (tmp_path / "100" / MANIFEST).unlink()
    with pytest.raises(CheckpointError, match=r"holds no complete <t_env> checkpoint directory \(found: 100/: no"):
        find_checkpoint(tmp_path)


def test_paths_resolve_and_a_checkpoint_must_be_named_by_its_step(tmp_path, monkeypatch):
    path = write_checkpoint_dir(tmp_path / "models" / "tok", 100, lambda d: write_files(d, "learner.pt"), keep=0)
    monkeypatch.chdir(path)
    assert find_checkpoint(".") == path.resolve() and find_checkpoint(".").parent.name == "tok"
    path.rename(tmp_path / "models" / "tok" / "mybest")
    with pytest.raises(CheckpointError, match="is not named by its env step"):
        find_checkpoint(tmp_path / "models" / "tok" / "mybest")


@pytest.mark.parametrize("content", [b"[1, 2]", b'{"lr": "\xff\xfe"}', b"{not json"])
def test_a_bad_config_json_is_a_checkpoint_error(tmp_path, content):
    (tmp_path / "config.json").write_bytes(content)
    with pytest.raises(CheckpointError, match=f"{tmp_path / 'config.json'}"):
        read_checkpoint_config(tmp_path)
    write_manifest(tmp_path)
    (tmp_path / "config.json").write_bytes(b"{}")
    with pytest.raises(CheckpointError, match="is corrupt"):
        read_checkpoint_config(tmp_path)


def test_sigkill_while_rewriting_a_step_keeps_the_old_checkpoint(tmp_path):
    models = tmp_path / "models"
    write_checkpoint_dir(models, 200, lambda d: (d / "learner.pt").write_bytes(b"old"), keep=3)
    sigkill_mid_checkpoint(models, 200, tmp_path)
    assert find_checkpoint(models) == (models / "200").resolve()
    assert (models / "200" / "learner.pt").read_bytes() == b"old"
    write_checkpoint_dir(models, 200, lambda d: (d / "learner.pt").write_bytes(b"new"), keep=3)  # a retry succeeds
    assert (models / "200" / "learner.pt").read_bytes() == b"new" and sorted(os.listdir(models)) == ["200"]


def test_a_full_disk_names_the_path_removes_the_partial_and_keeps_the_previous(tmp_path):
    with mounted_tmpfs(tmp_path / "disk", size_kib=256) as disk:
        models = disk / "models" / "tok"
        write_checkpoint_dir(models, 100, lambda d: save_state_dicts({"w": torch.zeros(10)}, d / "learner.pt"), keep=0)
        big = {"w": torch.zeros(1024 * 1024)}  # 4 MiB into 256 KiB
        with pytest.raises(CheckpointWriteError) as err:
            write_checkpoint_dir(models, 200, lambda d: save_state_dicts(big, d / "learner.pt"), keep=0)
        message = str(err.value)
        assert "no space left on device" in message and str(models / ".200.tmp") in message
        assert f"the previous checkpoint {models / '100'} is kept" in message
        assert sorted(os.listdir(models)) == ["100"]
        assert find_checkpoint(models) == models / "100"
        assert load_state_dicts(models / "100" / "learner.pt", {})["w"].shape == (10,)
