"""Markdown tables of :func:`gsdit.dit.memory_estimate.estimate` reports (what ``gsdit dit memory`` prints).

Sizes are in GiB (2³⁰ bytes, as ``torch.cuda.max_memory_allocated`` / 2³⁰ in ``benchmarks/dit_gpu.py``) and
parameters in billions (10⁹). Every peak printed here is an estimate, never a measurement.
"""

from __future__ import annotations

from gsdit.dit.memory_estimate import INFERENCE_MODES

__all__ = ["gib", "counts_table", "peaks_table", "stages_table", "to_markdown"]

GiB = 2**30

_COMPONENTS = (
    ("transformer", "transformer (base)"),
    ("transformer_gsdit", "transformer (GS-DiT, widened)"),
    ("vae", "VAE (encoder + decoder)"),
    ("text_encoder", "T5-XXL encoder"),
)
_MODE_LABELS = {
    "none": 'none (`pipe.to("cuda")`)',
    "model_cpu_offload": "`enable_model_cpu_offload()`",
    "model_cpu_offload+vae_tiling": "`enable_model_cpu_offload()` + `enable_vae_tiling()`",
    "model_cpu_offload+vae_tiling+vae_slicing": "… + `enable_vae_tiling()` + `enable_vae_slicing()`",
    "sequential_cpu_offload": "`enable_sequential_cpu_offload()`",
}
_STAGE_LABELS = {
    "text": "T5 (one prompt)",
    "encode": "VAE encode of the guidance frames",
    "encode_tiled": "… tiled",
    "encode_tiled_sliced": "… tiled and sliced",
    "step": "denoiser step (CFG batch 2)",
    "decode": "VAE decode",
    "decode_tiled": "… tiled",
    "carried": "carried across stages",
}


def gib(nbytes: int | None, digits: int = 2) -> str:
    """``nbytes`` as GiB with ``digits`` decimals ("—" for None)."""
    return "—" if nbytes is None else f"{nbytes / GiB:.{digits}f}"


def _workload(r: dict) -> str:
    w = r["workload"]
    return f"{r['model']} {w['frames']}×{w['height']}×{w['width']}"


def counts_table(reports: list[dict]) -> str:
    """Parameters and weight bytes per component and dtype, one block of rows per model."""
    rows = [
        "| model | component | parameters | fp32 GiB | bf16 GiB | fp16 GiB | int8 / fp8 GiB |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    seen = set()
    for r in reports:
        if r["model"] in seen:
            continue
        seen.add(r["model"])
        comps = r["components"]
        for key, label in _COMPONENTS:
            c = comps[key]
            b = c["bytes"]
            rows.append(
                f"| {r['model']} | {label} | {c['params']:,} | {gib(b['fp32'])} | {gib(b['bf16'])} "
                f"| {gib(b['fp16'])} | {gib(b['int8/fp8'])} |"
            )
        total = {
            dt: sum(comps[k]["bytes"][dt] for k in ("transformer_gsdit", "vae", "text_encoder")) for dt in b
        }
        n = sum(comps[k]["params"] for k in ("transformer_gsdit", "vae", "text_encoder"))
        rows.append(
            f"| {r['model']} | **GS-DiT pipeline** | {n:,} | {gib(total['fp32'])} | {gib(total['bf16'])} "
            f"| {gib(total['fp16'])} | {gib(total['int8/fp8'])} |"
        )
    return "\n".join(rows)


def _peak_cell(m: dict) -> str:
    if m["peak_bytes"] is None:
        return f"fails ({m['stage']})"
    return f"{gib(m['peak_bytes'], 1)} ({m['stage']})"


def peaks_table(reports: list[dict]) -> str:
    """Estimated peak GPU memory per inference mode and for a training step, one column per report."""
    head = "| option | " + " | ".join(_workload(r) for r in reports) + " |"
    rows = [head, "| --- |" + " ---: |" * len(reports)]
    for mode in INFERENCE_MODES:
        cells = [_peak_cell(r["inference"]["modes"][mode]) for r in reports]
        rows.append(f"| {_MODE_LABELS[mode]} | " + " | ".join(cells) + " |")
    if all("training" in r for r in reports):
        cells = [f"{gib(r['training']['peak_bytes'], 1)} ({r['training']['phase']})" for r in reports]
        rows.append(
            "| training step (fp32 master, bf16 autocast, checkpointing, AdamW, batch 1) | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(rows)


def stages_table(reports: list[dict]) -> str:
    """Traced activation GiB of each inference stage, one column per report."""
    head = "| stage (activations, bf16) | " + " | ".join(_workload(r) for r in reports) + " |"
    rows = [head, "| --- |" + " ---: |" * len(reports)]
    for key, label in _STAGE_LABELS.items():
        cells = []
        for r in reports:
            inf = r["inference"]
            cells.append(
                "fails" if key in inf["stage_errors"] else gib(inf["stage_activation_bytes"].get(key), 2)
            )
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def to_markdown(reports: list[dict]) -> str:
    """The three tables with a one-line legend each; stage errors listed below."""
    errors = sorted(
        {f"{_workload(r)}: {k}: {v}" for r in reports for k, v in r["inference"]["stage_errors"].items()}
    )
    parts = [
        "Parameters (counted on meta-device models of the published configs) and weight bytes:",
        counts_table(reports),
        "Estimated peak GPU memory, GiB (in parentheses: the term that sets the peak); not measured:",
        peaks_table(reports),
        "Activation GiB per inference stage (traced on the meta device):",
        stages_table(reports),
    ]
    if errors:
        parts.append(
            "Stages that fail on these shapes (the same code raises on a GPU):\n"
            + "\n".join(f"- {e}" for e in errors)
        )
    return "\n\n".join(parts) + "\n"
