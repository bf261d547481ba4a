# 8 GPUs of one machine, plain DDP, bf16 (the paper's global batch 8 = train_batch_size 1 x 8 GPUs).
# 2B full fine-tuning needs ~27 GB/GPU for weights + grads + AdamW before activations.
#   accelerate launch --config_file configs/dit/accelerate_ddp_8gpu.yaml -m gsdit.dit.train --config configs/dit/paper.yaml
compute_environment: LOCAL_MACHINE
distributed_type: MULTI_GPU
num_machines: 1
num_processes: 8
machine_rank: 0
gpu_ids: all
mixed_precision: bf16
rdzv_backend: static
same_network: true
use_cpu: false
main_training_function: main
