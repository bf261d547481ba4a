"""Reliability of GS-DiT's entry points (``gsdit train dit``, ``gsdit generate`` and their library
functions; ``gsdit dit pairs`` is in test_dit_pairs.py): bad input is refused in one line before anything is
written, paths from users or files stay where they belong, and a damaged checkpoint never ends a resume in
a traceback.

Categories: ``config`` (TrainConfig fields and config files), ``path`` (run names and manifest entries that
leave their folder), ``resume`` (damaged checkpoints, bad resume paths), ``generate`` (devices, sampling
options, checkpoint sources). Each docstring says whether the case failed before this suite ("defect
before") or was already answered well ("clean before").
"""

from __future__ import annotations

import logging
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from harness import assert_refused

from gsdit.dit import checks
from gsdit.dit.checks import check_generate_options, resolve_dit_source
from gsdit.dit.config import TrainConfig, load_config
from gsdit.dit.data import CachedGuidanceDataset, read_manifest
from gsdit.dit.generate import generate_from_guidance, load_pipeline
from gsdit.dit.train import train_dit
from gsdit.dit.train_state import checkpoint_problem
from gsdit.errors import InputError
from gsdit.io.video import write_video
from gsdit.utils.names import inside, safe_name


def _train(tmp_path: Path, *sets: str, config: str = "tiny-cpu") -> list[str]:
    """argv of ``gsdit train dit`` writing (if it wrote at all) under tmp_path/a/runs."""
    argv = ["train", "dit", "--config", config, "--set", f"output_dir={tmp_path / 'a' / 'runs'}"]
    for s in sets:
        argv += ["--set", s]
    return argv


# ---------------------------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    "setting, needle",
    [
        ("lr_warmup_steps=-5", "lr_warmup_steps"),
        ("stop_after_steps=-5", "stop_after_steps"),
        ("stop_after_steps=0", "stop_after_steps"),
        ("log_every=0", "log_every"),
        ("checkpoints_total_limit=0", "checkpoints_total_limit"),
        ("sample_steps=0", "sample_steps"),
        ("synthetic_samples=0", "synthetic_samples"),
        ("tiny_num_layers=0", "tiny_num_layers"),
        ("mask_cell=0", "mask_cell"),
        ("dataloader_num_workers=-1", "dataloader_num_workers"),
        ("learning_rate=NaN", "learning_rate"),
        ("learning_rate=inf", "learning_rate"),
        ("adam_beta1=1.5", "adam_beta1"),
        ("adam_beta2=nan", "adam_beta2"),
        ("adam_epsilon=0", "adam_epsilon"),
        ("adam_weight_decay=-1", "adam_weight_decay"),
        ("max_grad_norm=nan", "max_grad_norm"),
        ("ema_decay=2", "ema_decay"),
        ("caption_dropout=nan", "caption_dropout"),
        ("lr_scheduler=bogus", "lr_scheduler"),
        ("lr_scheduler=piecewise_constant", "lr_scheduler"),
        ("seed=-1", "seed"),
        ("max_train_steps=1e400", "max_train_steps"),
        ("max_train_steps=1.5e0", "max_train_steps"),
        ("output_dir=", "output_dir"),
    ],
)
def test_config_bad_field_value_refused_before_writing(tmp_path, capsys, setting, needle):
    """A field value the run cannot use (negative counts, NaN/inf rates, unknown scheduler, bad seed) was
    accepted and trained, or crashed with a traceback after writing the run folder (defect before)."""
    assert_refused(_train(tmp_path, setting, "run_name=r"), tmp_path, capsys, needle)


@pytest.mark.parametrize(
    "setting, needle",
    [
        ("steps=-5", "steps"),
        ("steps=abc", "steps"),
        ("lr=NaN", "lr"),
        ("max_train_steps=-5", "max_train_steps"),
        ("max_train_steps=abc", "max_train_steps"),
        ("max_train_steps=2.5", "max_train_steps"),
        ("train_batch_size=0", "train_batch_size"),
        ("height=30", "height"),
        ("num_frames=8", "num_frames"),
        ("mixed_precision=xx", "mixed_precision"),
        ("guidance_source=video", "guidance_source"),
        ("ema=maybe", "ema"),
        ("learning_rate=-1", "learning_rate"),
    ],
)
def test_config_bad_field_value_refused_clean(tmp_path, capsys, setting, needle):
    """Unknown fields (``steps``, ``lr``: the fields are max_train_steps, learning_rate), unreadable numbers
    and values the old validate() knew (clean before)."""
    assert_refused(_train(tmp_path, setting), tmp_path, capsys, needle)


@pytest.mark.parametrize("item, needle", [("=5", "--set"), ("max_train_steps", "--set")])
def test_config_set_without_field_name(tmp_path, capsys, item, needle):
    """``--set =5`` (clean before, reported as the unknown field ''); ``--set FIELD`` without a value (clean
    before)."""
    argv = ["train", "dit", "--config", "tiny-cpu", "--set", f"output_dir={tmp_path / 'runs'}", "--set", item]
    assert_refused(argv, tmp_path, capsys, needle)


def test_config_refusal_leaves_an_existing_run_untouched(tmp_path, capsys):
    """A NaN learning rate wrote config.yaml, logs/ and cache/ into the run folder, then crashed (defect
    before): the existing folder of that name is left exactly as it was."""
    run_dir = tmp_path / "a" / "runs" / "r"
    (run_dir / "logs").mkdir(parents=True)
    (run_dir / "config.yaml").write_text("preset: tiny-cpu\n")
    assert_refused(_train(tmp_path, "run_name=r", "learning_rate=NaN"), tmp_path, capsys, "learning_rate")


def test_config_every_field_checked_in_one_place():
    """validate() checks every numeric field of TrainConfig (defect before: most were never checked)."""
    bad = {
        "tiny_num_layers": 0,
        "tiny_num_heads": 0,
        "tiny_head_dim": -1,
        "tiny_time_embed_dim": 0,
        "tiny_patch_size": 0,
        "tiny_patch_size_t": 0,
        "latent_scaling": float("nan"),
        "latent_norm": "per-pixel",
        "synthetic_samples": 0,
        "height": 0,
        "width": 8,
        "num_frames": 0,
        "mask_ratio": 1.5,
        "mask_cell": 0,
        "grid_cell": -1,
        "caption_dropout": -0.1,
        "dataloader_num_workers": -1,
        "train_batch_size": 0,
        "gradient_accumulation_steps": 0,
        "max_train_steps": 0,
        "learning_rate": float("nan"),
        "lr_warmup_steps": -1,
        "adam_beta1": -0.1,
        "adam_beta2": 1.0,
        "adam_weight_decay": float("inf"),
        "adam_epsilon": -1e-8,
        "max_grad_norm": -1.0,
        "ema_decay": float("nan"),
        "seed": 2**32,
        "stop_after_steps": 0,
        "checkpointing_steps": 0,
        "checkpoints_total_limit": -1,
        "log_every": 0,
        "sample_steps": 0,
        "lr_scheduler": "nope",
        "guidance_encoding": "pad9",
        "run_name": "a/b",
        "preset_name": "..",
    }
    numeric = {
        f
        for f, tp in TrainConfig.__annotations__.items()
        if any(t in str(tp) for t in ("int", "float")) and f not in ("use_8bit_adam",)
    }
    assert numeric <= set(bad), sorted(numeric - set(bad))
    for field, value in bad.items():
        with pytest.raises(InputError, match=field.split("_")[0]):
            load_config("tiny-cpu", {field: value})


@pytest.mark.parametrize(
    "sets, needle",
    [
        ((), "vae_path"),  # small-cpu's default weights/gsdit-vae-cpu-small, absent in a test's cwd
        (("vae_path=/no/such/vae",), "vae_path /no/such/vae"),
        (("latent_scaling=0",), "latent_scaling"),
        (("vae_path=",), "vae_path"),
    ],
)
def test_config_small_cpu_vae_path_refused_before_writing(tmp_path, capsys, monkeypatch, sets, needle):
    """small-cpu needs the trained small VAE: a missing or empty ``vae_path`` and a non-positive scaling are
    refused in one line before the run folder is made (new preset, clean)."""
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "pairs"
    (data / "s0").mkdir(parents=True)
    for f in ("video.mp4", "guidance.mp4", "caption.txt"):
        (data / "s0" / f).write_text("")
    sets = (f"data_dir={data}", *sets)
    assert_refused(_train(tmp_path, *sets, config="small-cpu"), tmp_path, capsys, needle)


def test_config_vae_path_needs_a_vae_folder(tmp_path, capsys):
    """A ``vae_path`` folder that is not a diffusers AutoencoderKLCogVideoX (no config.json, another class)
    is refused in one line (new field, clean)."""
    (tmp_path / "v").mkdir()
    assert_refused(_train(tmp_path, f"vae_path={tmp_path / 'v'}"), tmp_path, capsys, "no VAE folder")
    (tmp_path / "v" / "config.json").write_text('{"_class_name": "AutoencoderKL"}')
    assert_refused(_train(tmp_path, f"vae_path={tmp_path / 'v'}"), tmp_path, capsys, "AutoencoderKLCogVideoX")


def test_config_unknown_preset(tmp_path, capsys):
    """An unknown preset name (clean before)."""
    assert_refused(_train(tmp_path, config="tiny-gpu"), tmp_path, capsys, "tiny-gpu")


def test_config_malformed_yaml(tmp_path, capsys):
    """A YAML syntax error printed the parser's multi-line message (defect before): now one line."""
    f = tmp_path / "bad.yaml"
    f.write_text("preset: tiny-cpu\nheight: [64\nwidth: 64\n")
    assert_refused(_train(tmp_path, config=str(f)), tmp_path, capsys, "bad.yaml", "cannot parse")


def test_config_malicious_yaml_constructs_nothing(tmp_path, capsys):
    """A config with a python/object tag must not run anything (safe_load; clean before, but its refusal
    spanned several lines: defect before)."""
    marker = tmp_path / "PWNED"
    f = tmp_path / "evil.yaml"
    f.write_text(f'preset: tiny-cpu\nrun_name: !!python/object/apply:os.system ["touch {marker}"]\n')
    assert_refused(_train(tmp_path, config=str(f)), tmp_path, capsys, "evil.yaml")
    assert not marker.exists()


def test_config_file_unknown_field(tmp_path, capsys):
    """A config file with a field TrainConfig does not have (clean before)."""
    f = tmp_path / "c.yaml"
    f.write_text("preset: tiny-cpu\nlearning_rat: 0.1\n")
    assert_refused(_train(tmp_path, config=str(f)), tmp_path, capsys, "learning_rat")


def test_config_file_preset_not_a_name(tmp_path, capsys):
    """``preset: [a, b]`` raised TypeError (unhashable list) with a traceback (defect before)."""
    f = tmp_path / "c.yaml"
    f.write_text("preset: [tiny-cpu, paper]\n")
    assert_refused(_train(tmp_path, config=str(f)), tmp_path, capsys, "preset")


def test_config_file_not_a_mapping_or_json(tmp_path, capsys):
    """A YAML list and broken JSON as config files (clean before)."""
    f = tmp_path / "c.yaml"
    f.write_text("- height\n- 64\n")
    assert_refused(_train(tmp_path, config=str(f)), tmp_path, capsys, "mapping")
    j = tmp_path / "c.json"
    j.write_text('{"height": 64,')
    assert_refused(_train(tmp_path, config=str(j)), tmp_path, capsys, "c.json")


def test_config_bool_is_not_a_number():
    """``max_train_steps: true`` in a file read as 1 step (defect before)."""
    with pytest.raises(InputError, match="max_train_steps"):
        load_config("tiny-cpu", {"max_train_steps": True})


# ---------------------------------------------------------------------------------------------- path
@pytest.mark.parametrize("name", ["../../x", "..", "sub/run", "/tmp/gsdit-abs-run", "a\\b", "~x"])
def test_path_run_name_escape_refused(tmp_path, capsys, name):
    """``--set run_name=../../x`` wrote a whole run outside output_dir (defect before)."""
    assert_refused(_train(tmp_path, f"run_name={name}", "max_train_steps=1"), tmp_path, capsys, "run_name")
    assert not Path("/tmp/gsdit-abs-run").exists()


def test_path_preset_name_escape_refused(tmp_path, capsys):
    """The default run name starts with preset_name: ``preset_name=../../x`` escaped too (defect before)."""
    assert_refused(_train(tmp_path, "preset_name=../../x"), tmp_path, capsys, "preset_name")


def test_path_safe_name_and_inside(tmp_path):
    """The shared helpers: plain names pass, anything that could leave a folder is refused (new)."""
    assert safe_name("run-1.a", "run_name") == "run-1.a"
    for bad in ("", " ", ".", "..", "a/b", "a\\b", "/abs", "C:x", "a\0b"):
        with pytest.raises(InputError, match="run_name"):
            safe_name(bad, "run_name")
    assert inside(tmp_path, "samples/a.safetensors", "m") == tmp_path / "samples" / "a.safetensors"
    for bad in ("../x", "samples/../../x", "/etc/passwd", "", "C:\\x"):
        with pytest.raises(InputError, match="m"):
            inside(tmp_path, bad, "m")
    (tmp_path / "out").mkdir()
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "link").symlink_to(tmp_path / "out")
    with pytest.raises(InputError, match="link"):
        inside(tmp_path / "root", "link/a", "m")


def _fake_cache(root: Path, file: str) -> Path:
    """A latent cache whose manifest matches tiny-cpu but lists ``file`` as its one sample."""
    import json

    root.mkdir(parents=True)
    manifest = dict(
        format="gsdit-dit-cache",
        version=1,
        settings=dict(num_frames=17, guidance_source="render", guidance_encoding="single"),
        height=64,
        width=64,
        latent_frames=5,
        latent_channels=4,
        scaling_factor=1.0,
        max_text_seq_length=8,
        samples=[dict(name="s", caption="", file=file)],
    )
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


@pytest.mark.parametrize("entry", ["../../outside.safetensors", "/etc/passwd", "samples/../../x"])
def test_path_cache_manifest_entry_escape_refused(tmp_path, capsys, entry):
    """A cache manifest's sample file was joined to the cache unchecked, so a manifest could make training
    read any file (defect before); refused up front, in the library and the CLI."""
    cache = _fake_cache(tmp_path / "cache", entry)
    with pytest.raises(InputError, match="leaves"):
        CachedGuidanceDataset(cache)
    with pytest.raises(InputError, match="leaves"):
        read_manifest(cache)
    assert_refused(_train(tmp_path, f"cache_dir={cache}"), tmp_path, capsys, "leaves")


def test_path_cache_manifest_malformed(tmp_path, capsys):
    """A manifest that is not JSON raised JSONDecodeError with a traceback (defect before)."""
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "manifest.json").write_text("{not json")
    assert_refused(_train(tmp_path, f"cache_dir={cache}"), tmp_path, capsys, "manifest.json")


def test_path_cache_missing_sample_file(tmp_path):
    """A manifest listing a file that is not there failed only mid-training (defect before)."""
    cache = _fake_cache(tmp_path / "cache", "samples/s.safetensors")
    with pytest.raises(InputError, match="lacks"):
        CachedGuidanceDataset(cache)


# ---------------------------------------------------------------------------------------------- resume
SMALL = dict(
    height=32,
    width=32,
    num_frames=9,
    synthetic_samples=2,
    train_batch_size=1,
    tiny_num_layers=1,
    max_train_steps=3,
    checkpointing_steps=1,
    checkpoints_total_limit=None,
    final_sample=False,
    tensorboard=False,
)


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory) -> Path:
    """A tiny run stopped at step 2 of 3, with checkpoints 1 and 2 (copied by each test)."""
    out = tmp_path_factory.mktemp("dit-resume")
    return train_dit("tiny-cpu", dict(SMALL, output_dir=str(out), run_name="r", stop_after_steps=2))


def _copy_run(src: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "runs" / src.name
    shutil.copytree(src, dst)
    return dst


def _truncate(f: Path) -> None:
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])


def test_resume_truncated_newest_checkpoint_falls_back(stopped_run, tmp_path, caplog):
    """A truncated newest checkpoint crashed the resume in safetensors (defect before): the run resumes
    from the newest intact one, with a warning naming the damaged one."""
    run_dir = _copy_run(stopped_run, tmp_path)
    ckpts = run_dir / "checkpoints"
    _truncate(ckpts / "checkpoint-0000002" / "model.safetensors")
    assert "model.safetensors" in checkpoint_problem(ckpts / "checkpoint-0000002")
    assert checkpoint_problem(ckpts / "checkpoint-0000001") is None
    with caplog.at_level(logging.WARNING, logger="gsdit.dit.train_state"):
        out = train_dit("tiny-cpu", dict(SMALL, output_dir=str(tmp_path / "runs"), resume=str(run_dir)))
    assert out == run_dir and (run_dir / "final").is_dir()
    assert any("checkpoint-0000002" in r.getMessage() for r in caplog.records)
    steps = [line.split(",")[0] for line in (run_dir / "logs" / "train_log.csv").read_text().splitlines()[1:]]
    assert steps == ["1", "2", "3"]  # step 2 was redone from checkpoint 1


@pytest.mark.parametrize("damaged", ["optimizer.bin", "ema.safetensors", "train_state.json", "scheduler.bin"])
def test_resume_named_damaged_checkpoint_refused(stopped_run, tmp_path, capsys, damaged):
    """Resuming a named checkpoint with a truncated file ended in a traceback (defect before): one line
    naming the checkpoint and the file, nothing written."""
    run_dir = _copy_run(stopped_run, tmp_path)
    ckpt = run_dir / "checkpoints" / "checkpoint-0000002"
    _truncate(ckpt / damaged)
    argv = ["train", "dit", "--config", "tiny-cpu", "--resume", ckpt]
    for k, v in SMALL.items():
        argv += ["--set", f"{k}={v}"]
    assert_refused(argv, tmp_path, capsys, "checkpoint-0000002", damaged)


def test_resume_every_checkpoint_damaged(stopped_run, tmp_path, capsys):
    """All checkpoints truncated: one line, nothing written (defect before)."""
    run_dir = _copy_run(stopped_run, tmp_path)
    for c in (run_dir / "checkpoints").iterdir():
        _truncate(c / "model.safetensors")
    assert_refused(
        ["train", "dit", "--config", "tiny-cpu", "--resume", run_dir],
        tmp_path,
        capsys,
        "damaged",
        str(run_dir),
    )


class _Call:
    """Pickles as ``func(*args)``: what a malicious file makes the loader call."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def test_resume_pickled_rng_state_with_a_payload_never_runs(stopped_run, tmp_path, capsys):
    """accelerate keeps the RNG states of a checkpoint as a pickle, ``random_states_0.pkl``. One whose pickle
    calls ``os.system`` was skipped by accelerate ("Could not load random states": it loads it with
    ``weights_only=True``, so the payload never ran) and the run went on with other random numbers, no longer
    the same next losses (defect before): now the checkpoint counts as damaged, one line names it and the
    file, nothing is run or written."""
    import os

    import torch

    run_dir = _copy_run(stopped_run, tmp_path)
    ckpt = run_dir / "checkpoints" / "checkpoint-0000002"
    marker = tmp_path / "marker"
    (pkl,) = ckpt.glob("random_states_*.pkl")
    torch.save({"step": 2, "random_state": _Call(os.system, f"touch {marker}")}, pkl)
    assert "random_states_0.pkl: not plain RNG state" in checkpoint_problem(ckpt)
    argv = ["train", "dit", "--config", "tiny-cpu", "--resume", ckpt]
    for k, v in SMALL.items():
        argv += ["--set", f"{k}={v}"]
    assert_refused(argv, tmp_path, capsys, "checkpoint-0000002", "random_states_0.pkl")
    assert not marker.exists()
    assert checkpoint_problem(stopped_run / "checkpoints" / "checkpoint-0000002") is None  # the real one


def test_resume_missing_path(tmp_path, capsys):
    """``--resume`` of a folder that does not exist (clean before)."""
    assert_refused(_train(tmp_path) + ["--resume", tmp_path / "nothing"], tmp_path, capsys, "nothing")


def test_resume_folder_without_checkpoints(tmp_path, capsys):
    """``--resume`` of a folder without checkpoints (clean before)."""
    (tmp_path / "empty").mkdir()
    assert_refused(_train(tmp_path) + ["--resume", tmp_path / "empty"], tmp_path, capsys, "checkpoint")


# ---------------------------------------------------------------------------------------------- generate
@pytest.fixture
def gen_video(tmp_path) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    write_video(d / "clip.mp4", np.full((9, 32, 32, 3), 128, np.uint8), fps=8)
    np.save(d / "depth.npy", np.full((9, 32, 32), 2.0, np.float32))
    return d


def _generate(tmp_path: Path, video: Path, *args) -> list:
    d = video
    return [
        "generate",
        d / "clip.mp4",
        "--depth",
        d / "depth.npy",
        "-t",
        "static",
        "--out",
        tmp_path / "o",
        *args,
    ]


def test_generate_cuda_without_cuda(tmp_path, capsys, gen_video, tiny_gsdit):
    """``generate --device cuda`` without CUDA loaded the model, then failed in torch with a traceback
    (defect before): one line before loading."""
    import torch

    if torch.cuda.is_available():
        pytest.skip("CUDA is available here")
    argv = _generate(tmp_path, gen_video, "--dit", tiny_gsdit, "--device", "cuda")
    assert_refused(argv, tmp_path, capsys, "cuda", "CUDA is not available")
    with pytest.raises(InputError, match="CUDA"):
        load_pipeline(tiny_gsdit, device="cuda:0")


def test_generate_unknown_device(tmp_path, capsys, gen_video):
    """``--device gpu`` raised torch's RuntimeError with a traceback (defect before)."""
    (tmp_path / "dit").mkdir()
    assert_refused(
        _generate(tmp_path, gen_video, "--dit", tmp_path / "dit", "--device", "gpu"), tmp_path, capsys, "gpu"
    )


@pytest.mark.parametrize(
    "steps, scale, needle",
    [
        (0, 6.0, "--steps"),
        (-3, 6.0, "--steps"),
        (50, float("nan"), "--guidance-scale"),
        (50, float("inf"), "--guidance-scale"),
        (50, -1.0, "--guidance-scale"),
    ],
)
def test_generate_sampling_options_checked_first(tmp_path, steps, scale, needle):
    """``generate --steps 0`` / a non-finite guidance scale were refused only after rendering every camera
    (defect before): check_generate_options refuses them before any work, and generate_from_guidance before
    loading the model."""
    (tmp_path / "dit").mkdir()
    with pytest.raises(InputError, match=needle):
        check_generate_options(steps, scale, "cpu", str(tmp_path / "dit"))
    with pytest.raises(InputError, match="num_inference_steps" if needle == "--steps" else "guidance_scale"):
        generate_from_guidance(
            [np.zeros((9, 32, 32, 3), np.uint8)],
            tmp_path / "missing",
            num_inference_steps=steps,
            guidance_scale=scale,
        )
    assert check_generate_options(2, 6.0, "cpu", str(tmp_path / "dit")) == str(tmp_path / "dit")


@pytest.fixture(scope="module")
def tiny_gsdit(tmp_path_factory) -> Path:
    from gsdit.dit.tiny import save_tiny_gsdit

    return save_tiny_gsdit(tmp_path_factory.mktemp("tiny-gsdit") / "dit")


@pytest.mark.parametrize(
    "args, needle", [(["--steps", "0"], "--steps"), (["--guidance-scale", "nan"], "--guidance")]
)
def test_generate_cli_sampling_options_refused_before_rendering(
    tmp_path, capsys, gen_video, tiny_gsdit, args, needle
):
    """``generate --steps 0`` rendered every camera, then refused (defect before)."""
    assert_refused(_generate(tmp_path, gen_video, "--dit", tiny_gsdit, *args), tmp_path, capsys, needle)


@pytest.mark.parametrize(
    "dit", ["runs/x/final", "./final", "missing-dir", "~/no-such-gsdit-ckpt", "in/nothing"]
)
def test_generate_missing_dit_path_fails_fast(tmp_path, capsys, monkeypatch, gen_video, dit):
    """A ``--dit`` path that does not exist waited for the hub (~6-28 s) before failing (defect before):
    a path-shaped string fails at once, naming it."""
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    assert_refused(_generate(tmp_path, gen_video, "--dit", dit), tmp_path, capsys, dit, "does not exist")
    assert time.perf_counter() - t0 < 5


def test_generate_dit_is_a_file(tmp_path, capsys, gen_video):
    """``--dit`` naming a file (clean before: diffusers' one-line "not a valid JSON file")."""
    f = tmp_path / "model.safetensors"
    f.write_bytes(b"x")
    assert_refused(_generate(tmp_path, gen_video, "--dit", f), tmp_path, capsys, "model.safetensors")


def test_generate_hub_id_offline_fails_fast(tmp_path, capsys, monkeypatch, gen_video):
    """A hub id with no network retried for ~23 s before failing (defect before): with HF_HUB_OFFLINE set,
    or when the hub does not answer, one line at once naming the model and how to pass a local folder."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    t0 = time.perf_counter()
    line = assert_refused(
        _generate(tmp_path, gen_video, "--dit", "nobody-gsdit/no-model"),
        tmp_path,
        capsys,
        "nobody-gsdit/no-model",
    )
    assert "local" in line and time.perf_counter() - t0 < 5
    monkeypatch.delenv("HF_HUB_OFFLINE")
    monkeypatch.setenv("HF_ENDPOINT", "http://127.0.0.1:9")  # nothing listens there: no connection
    checks._hub_reachable.cache_clear()
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="offline"):
        resolve_dit_source("nobody-gsdit/no-model")
    assert time.perf_counter() - t0 < 5
    checks._hub_reachable.cache_clear()


def test_generate_hub_id_offline_uses_the_local_cache(tmp_path, monkeypatch):
    """Offline, a hub id that is in the local hub cache resolves to its snapshot folder instead of retrying
    the hub (defect before: ~23 s of retries, then diffusers' fallback)."""
    from huggingface_hub import constants

    snap = tmp_path / "hub" / "models--owner--model" / "snapshots" / ("a" * 40)
    snap.mkdir(parents=True)
    (snap / "model_index.json").write_text("{}")
    (tmp_path / "hub" / "models--owner--model" / "refs").mkdir()
    (tmp_path / "hub" / "models--owner--model" / "refs" / "main").write_text("a" * 40)
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert Path(resolve_dit_source("owner/model")) == snap.resolve()


def test_generate_missing_dit_library(tmp_path):
    """load_pipeline / generate_from_guidance with a missing checkpoint (clean before)."""
    with pytest.raises(InputError, match="does not exist"):
        load_pipeline(tmp_path / "missing", device="cpu")


def test_demo_generate_refuses_a_missing_dit_before_any_work(tmp_path, capsys):
    """``demo --generate`` (new): a --dit path that does not exist, before the scene is made (clean: new)."""
    argv = ["demo", "--generate", "--dit", tmp_path / "no-such-dit", "--out", tmp_path / "demo"]
    assert_refused(argv, tmp_path, capsys, "--dit", "does not exist")


def test_demo_generate_refuses_a_size_gsdit_cannot_take(tmp_path, capsys):
    """``demo --generate --size`` not divisible by 16: refused after loading, before any rendering (new)."""
    from gsdit.dit.tiny import save_tiny_gsdit

    dit = save_tiny_gsdit(tmp_path / "dit")
    argv = ["demo", "--generate", "--dit", dit, "--size", "40x56", "--out", tmp_path / "demo"]
    assert_refused(argv, tmp_path, capsys, "--size", "16")
