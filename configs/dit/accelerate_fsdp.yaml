# 8 GPUs, PyTorch FSDP (full sharding of weights, gradients and optimiser state), one FSDP unit per
# CogVideoXBlock, bf16. Checkpoints gather a full state dict on rank 0. EMA is not supported with FSDP.
#   accelerate launch --config_file configs/dit/accelerate_fsdp.yaml -m gsdit.dit.train --config configs/dit/paper.yaml
compute_environment: LOCAL_MACHINE
distributed_type: FSDP
fsdp_config:
  fsdp_version: 1
  fsdp_sharding_strategy: FULL_SHARD
  fsdp_auto_wrap_policy: TRANSFORMER_BASED_WRAP
  fsdp_transformer_layer_cls_to_wrap: CogVideoXBlock
  fsdp_backward_prefetch: BACKWARD_PRE
  fsdp_forward_prefetch: false
  fsdp_state_dict_type: FULL_STATE_DICT
  fsdp_offload_params: false
  fsdp_sync_module_states: true
  fsdp_use_orig_params: true
  fsdp_cpu_ram_efficient_loading: false
  fsdp_activation_checkpointing: false
num_machines: 1
num_processes: 8
machine_rank: 0
gpu_ids: all
mixed_precision: bf16
rdzv_backend: static
same_network: true
use_cpu: false
main_training_function: main
