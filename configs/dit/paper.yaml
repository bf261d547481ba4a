# GS-DiT paper setting (GS-DiT §4 / appendix): CogVideoX-2b base, 320x512, 49 frames, global batch 8
# (1 per GPU x 8 GPUs), lr 3e-5, 100k steps. Launch: accelerate launch --config_file
# configs/dit/accelerate_deepspeed_zero2.yaml -m gsdit.dit.train --config configs/dit/paper.yaml --set data_dir=DATA

preset: paper
base_model: THUDM/CogVideoX-2b  # CogVideoX base / GS-DiT checkpoint; None: tiny random
tiny_num_layers: 2  # transformer blocks of the tiny random model (only when base_model is None)
tiny_num_heads: 4  # attention heads of the tiny random transformer (only when base_model is None)
tiny_head_dim: 8  # channels per head of the tiny random transformer (only when base_model is None)
tiny_time_embed_dim: 16  # timestep embedding width of the tiny transformer (base_model None)
vae_path: null  # AutoencoderKLCogVideoX folder for the tiny base (base_model None); None: random
latent_scaling: null  # VAE scaling_factor set in the tiny base; None: 1/std of data (vae_path)
data_dir: null  # samples NAME/{video.mp4,guidance.mp4,caption.txt}; None: toy set (tiny only)
cache_dir: null  # latent/T5 cache from prepare_dataset (made if missing); None: RUN/cache
synthetic_samples: 8  # clips in the synthetic toy set (only when data_dir is None)
height: 320  # training height in pixels (multiple of 16)
width: 512  # training width in pixels (multiple of 16)
num_frames: 49  # frames per clip (8k+1; 49 -> 13 latent frames)
guidance_source: render  # "render" (guidance.mp4), "inpaint-a" or "inpaint-b" (baselines)
guidance_encoding: single  # VAE encoding of each guidance frame: "single" or "pad3-black"
mask_ratio: 0.4  # fraction of mask cells blacked out per guidance frame (inpaint-a / -b)
mask_cell: 16  # square cell size in pixels of the inpaint-a dispersed mask
grid_cell: 256  # square cell size in pixels of the inpaint-b grid mask
caption_dropout: 0.0  # probability of training a sample with the empty prompt (enables CFG)
sample_posterior: true  # draw x0 from the VAE posterior each step (False: its mean)
dataloader_num_workers: 0  # DataLoader worker processes
train_batch_size: 1  # clips per process per micro-step
gradient_accumulation_steps: 1  # micro-steps per optimiser step
max_train_steps: 100000  # optimiser steps
learning_rate: 3.0e-05  # peak learning rate
lr_scheduler: constant_with_warmup  # diffusers.optimization.get_scheduler name
lr_warmup_steps: 1000  # linear warm-up steps
adam_beta1: 0.9  # AdamW beta1
adam_beta2: 0.95  # AdamW beta2 (CogVideoX fine-tuning default)
adam_weight_decay: 0.0001  # AdamW weight decay
adam_epsilon: 1.0e-08  # AdamW epsilon
max_grad_norm: 1.0  # gradient clipping norm (0: off)
use_8bit_adam: false  # bitsandbytes AdamW8bit instead of torch AdamW
mixed_precision: bf16  # accelerate mixed precision: "no", "bf16" or "fp16"
gradient_checkpointing: true  # recompute transformer blocks in the backward pass
ema: false  # keep an exponential moving average of the weights (exported if on)
ema_decay: 0.9999  # EMA decay
seed: 42  # seed of weights (tiny), data order, noise and timesteps
output_dir: outputs/dit  # parent folder of run folders
run_name: null  # run folder name; None: "<preset>-<timestamp>"
resume: null  # continue a run: its folder or one of its checkpoint folders
stop_after_steps: null  # do at most N optimiser steps in this invocation (then resume)
checkpointing_steps: 1000  # save a resumable checkpoint every N optimiser steps
checkpoints_total_limit: 3  # keep at most this many checkpoints (None: all)
log_every: 10  # write a CSV / TensorBoard row every N optimiser steps
tensorboard: true  # also log to TensorBoard when the tensorboard package is installed
export_full_pipeline: true  # final/ holds the whole pipeline (False: transformer + gsdit.json)
final_sample: true  # generate one video from the first sample's guidance at the end
sample_steps: 50  # denoising steps of that final sample
preset_name: paper  # name of the preset the config started from (informational)
