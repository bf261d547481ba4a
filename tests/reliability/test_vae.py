"""Reliability of ``gsdit train vae`` (:mod:`gsdit.dit.train_vae`): bad options, seeds that would train on the
held-out scenes and run folders that do not fit ``--resume`` are refused in one ``error:`` line with exit
code 2, before anything is written (``harness.assert_refused``). All cases are new with the command."""

from __future__ import annotations

import json

import pytest
from harness import assert_refused


def _argv(tmp_path, *extra):
    return ["train", "vae", "--out", tmp_path / "run", *extra]


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--steps", "0"], "steps"),
        (["--set", "frames=16"], "frames"),
        (["--set", "eval_frames=8"], "eval_frames"),
        (["--set", "crop=[80, 48]"], "crop"),
        (["--set", "size=[64, 90]"], "size"),
        (["--set", "block_channels=[16, 32]"], "block_channels"),
        (["--set", "temporal=3"], "temporal"),
        (["--set", "temporal=2", "--set", "block_channels=[16]"], "block_channels"),
        (["--set", "temporal=2", "--set", "frames=16"], "2k+1"),
        (["--set", "block_channels=[12, 32, 64]"], "norm_groups"),
        (["--set", "lr=NaN"], "lr"),
        (["--set", "hole_prob=2"], "hole_prob"),
        (["--set", "bf16=yes"], "bf16"),
        (["--set", "bogus=1"], "bogus"),
        (["--set", "steps=1000000"], "steps x batch"),
    ],
)
def test_bad_option_refused(tmp_path, capsys, extra, needle):
    assert_refused(_argv(tmp_path, *extra), tmp_path, capsys, needle)


@pytest.mark.parametrize("base_seed", [0, 999, 500])
def test_training_seeds_reaching_the_held_out_scenes_refused(tmp_path, capsys, base_seed):
    """Training (or validation) scenes from seeds 0..999 would leak the held-out evaluation set."""
    assert_refused(_argv(tmp_path, "--set", f"base_seed={base_seed}"), tmp_path, capsys, "held-out")


def test_evaluation_seeds_outside_the_held_out_range_refused(tmp_path, capsys):
    assert_refused(_argv(tmp_path, "--set", "eval_first=990"), tmp_path, capsys, "eval_first")


def test_resume_without_a_checkpoint_refused(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    assert_refused(_argv(tmp_path, "--resume"), tmp_path, capsys, "--resume", "no checkpoint")


def test_existing_run_without_resume_refused(tmp_path, capsys):
    """Starting again in a folder that holds a run would overwrite its log and checkpoints."""
    ckpt = tmp_path / "run" / "checkpoints" / "step-0000002"
    ckpt.mkdir(parents=True)
    (tmp_path / "run" / "config.json").write_text(json.dumps({"steps": 4}))
    assert_refused(_argv(tmp_path), tmp_path, capsys, "--resume")


def test_resume_with_other_options_refused(tmp_path, capsys):
    ckpt = tmp_path / "run" / "checkpoints" / "step-0000002"
    ckpt.mkdir(parents=True)
    (tmp_path / "run" / "config.json").write_text(json.dumps({"steps": 4}))
    assert_refused(_argv(tmp_path, "--resume"), tmp_path, capsys, "other options")


def test_resume_with_unreadable_config_refused(tmp_path, capsys):
    ckpt = tmp_path / "run" / "checkpoints" / "step-0000002"
    ckpt.mkdir(parents=True)
    (tmp_path / "run" / "config.json").write_text("{not json")
    assert_refused(_argv(tmp_path, "--resume"), tmp_path, capsys, "config.json")


def test_out_is_a_file_refused(tmp_path, capsys):
    (tmp_path / "run").write_text("not a folder")
    assert_refused(_argv(tmp_path), tmp_path, capsys, "is a file")


@pytest.mark.parametrize(
    "value, needle",
    [("/nonexistent/vae", "init_from"), ("[1, 2]", "init_from")],
)
def test_init_from_that_is_no_vae_folder_refused(tmp_path, capsys, value, needle):
    """``init_from`` (new): a path without a VAE config, or a value that is no path (clean: new option)."""
    assert_refused(_argv(tmp_path, "--set", f"init_from={value}"), tmp_path, capsys, needle)


def test_init_from_a_vae_of_other_blocks_refused(tmp_path, capsys):
    """The VAE to start from must have the run's blocks; refused before a checkpoint is written."""
    from gsdit.dit.vae_model import build_vae

    src = tmp_path / "src"
    build_vae((8, 8, 8), 1, 4, 2, (16, 24)).save_pretrained(src)
    argv = _argv(tmp_path, "--set", f"init_from={src}", "--set", "block_channels=[8, 8, 16]")
    argv += ["--set", "norm_groups=2", "--set", "latent_channels=4", "--set", "size=[16, 24]"]
    argv += ["--set", "crop=[16, 24]"]
    assert_refused(argv, tmp_path, capsys, "block_out_channels")
