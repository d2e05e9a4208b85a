# td3_small_ln with 2-step critic targets (`loss.n_step: 2`): the agent of the
# paper-curriculum results. Over three seeds of the `paper` curriculum it was the only
# variant tried that beat the heuristic on S1, S2 and S3 with the intervals' lower ends
# above 0 (docs/training.md, "The paper curriculum").
description: TD3, small network, LayerNorm in the critics, 2-step returns.
network: {features: 256, hidden: [256, 128], critic_layer_norm: true}
optim: {actor_lr: 0.0001, critic_lr: 0.001}
loss: {gamma: 0.98, tau: 0.01, policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2, n_step: 2}
exploration: {sigma_init: 0.5, sigma_end: 0.05, annealing_frames: 30000}
replay: {size: 100000, batch_size: 256}
collector: {num_envs: 32, frames_per_batch: 256, init_random_frames: 2048, updates_per_batch: 48}
