# 8 GPUs, DeepSpeed ZeRO-2: optimiser state and gradients sharded over the GPUs, weights replicated.
# Batch size and accumulation come from the training config ("auto" in deepspeed_zero2.json); DeepSpeed clips
# gradients itself at the JSON's gradient_clipping (1.0 = the max_grad_norm default: keep them equal).
# Run from the repository root (the JSON path is relative). Needs `pip install deepspeed`.
#   accelerate launch --config_file configs/dit/accelerate_deepspeed_zero2.yaml -m gsdit.dit.train --config configs/dit/paper.yaml
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
deepspeed_config:
  deepspeed_config_file: configs/dit/deepspeed_zero2.json
  zero3_init_flag: false
num_machines: 1
num_processes: 8
machine_rank: 0
gpu_ids: all
rdzv_backend: static
same_network: true
use_cpu: false
main_training_function: main
