# Small GS-DiT trained on a 2-core CPU: the trained small VAE (weights/gsdit-vae-cpu-small), the tiny random
# T5, a 4-block transformer; 64x96, 17 frames; synthetic own-camera + novel-view pairs (see weights/ model card).
#   python benchmarks/dit_small_data.py --out PAIRS --num 300 --novel 300
#   OMP_NUM_THREADS=1 python -m gsdit.dit.train --config configs/dit/small-cpu.yaml --set data_dir=PAIRS

preset: small-cpu
base_model: null  # CogVideoX base / GS-DiT checkpoint; None: tiny random
tiny_num_layers: 4  # transformer blocks of the tiny random model (only when base_model is None)
tiny_num_heads: 4  # attention heads of the tiny random transformer (only when base_model is None)
tiny_head_dim: 32  # channels per head of the tiny random transformer (only when base_model is None)
tiny_time_embed_dim: 128  # timestep embedding width of the tiny transformer (base_model None)
vae_path: weights/gsdit-vae-cpu-small  # AutoencoderKLCogVideoX folder for the tiny base (base_model None); None: random
latent_scaling: null  # VAE scaling_factor set in the tiny base; None: 1/std of data (vae_path)
latent_norm: channel  # "scalar" (CogVideoX's scaling_factor) or "channel" (+ mean/std per channel)
data_dir: null  # samples NAME/{video.mp4,guidance.mp4,caption.txt}; None: toy set (tiny only)
cache_dir: null  # latent/T5 cache from prepare_dataset (made if missing); None: RUN/cache
synthetic_samples: 8  # clips in the synthetic toy set (only when data_dir is None)
height: 64  # training height in pixels (multiple of 16)
width: 96  # training width in pixels (multiple of 16)
num_frames: 17  # frames per clip (8k+1; 49 -> 13 latent frames)
guidance_source: render  # "render" (guidance.mp4), "inpaint-a" or "inpaint-b" (baselines)
guidance_encoding: single  # VAE encoding of each guidance frame: "single" or "pad3-black"
mask_ratio: 0.4  # fraction of mask cells blacked out per guidance frame (inpaint-a / -b)
mask_cell: 16  # square cell size in pixels of the inpaint-a dispersed mask
grid_cell: 256  # square cell size in pixels of the inpaint-b grid mask
caption_dropout: 0.1  # probability of training a sample with the empty prompt (enables CFG)
sample_posterior: true  # draw x0 from the VAE posterior each step (False: its mean)
dataloader_num_workers: 0  # DataLoader worker processes
train_batch_size: 8  # clips per process per micro-step
gradient_accumulation_steps: 1  # micro-steps per optimiser step
max_train_steps: 2000  # optimiser steps
learning_rate: 0.001  # peak learning rate
lr_scheduler: cosine  # diffusers.optimization.get_scheduler name
lr_warmup_steps: 100  # linear warm-up steps
adam_beta1: 0.9  # AdamW beta1
adam_beta2: 0.99  # AdamW beta2 (CogVideoX fine-tuning default)
adam_weight_decay: 0.0  # AdamW weight decay
adam_epsilon: 1.0e-08  # AdamW epsilon
max_grad_norm: 1.0  # gradient clipping norm (0: off)
use_8bit_adam: false  # bitsandbytes AdamW8bit instead of torch AdamW
mixed_precision: 'no'  # accelerate mixed precision: "no", "bf16" or "fp16"
gradient_checkpointing: false  # recompute transformer blocks in the backward pass
ema: true  # keep an exponential moving average of the weights (exported if on)
ema_decay: 0.995  # EMA decay
seed: 0  # seed of weights (tiny), data order, noise and timesteps
output_dir: outputs/dit  # parent folder of run folders
run_name: null  # run folder name; None: "<preset>-<timestamp>"
resume: null  # continue a run: its folder or one of its checkpoint folders
stop_after_steps: null  # do at most N optimiser steps in this invocation (then resume)
checkpointing_steps: 200  # save a resumable checkpoint every N optimiser steps
checkpoints_total_limit: 2  # keep at most this many checkpoints (None: all)
log_every: 5  # write a CSV / TensorBoard row every N optimiser steps
tensorboard: true  # also log to TensorBoard when the tensorboard package is installed
export_full_pipeline: true  # final/ holds the whole pipeline (False: transformer + gsdit.json)
final_sample: true  # generate one video from the first sample's guidance at the end
sample_steps: 20  # denoising steps of that final sample
preset_name: small-cpu  # name of the preset the config started from (informational)
