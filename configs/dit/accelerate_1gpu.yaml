# One GPU, bf16 mixed precision (fp32 master weights).
#   accelerate launch --config_file configs/dit/accelerate_1gpu.yaml -m gsdit.dit.train --config configs/dit/paper.yaml
compute_environment: LOCAL_MACHINE
distributed_type: 'NO'
num_machines: 1
num_processes: 1
gpu_ids: '0'
mixed_precision: bf16
use_cpu: false
main_training_function: main
