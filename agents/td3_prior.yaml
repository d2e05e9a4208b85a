# The main job's agent: td3_small started from the heuristic commander's data.
# Heuristic transitions fill a buffer of their own (16k frames per stage), the actor is
# cloned from them and the critics evaluate that clone before the first online batch
# (500 updates), every update batch is half online, half heuristic, and the actor's
# loss keeps a cloning term (TD3+BC with alpha 0.5); the critics are layer-normalised
# and learn from 2-step returns. Chosen by ablation over three seeds (docs/training.md).
# 6 gradient steps per 256-frame batch over the `quick` curriculum's 128k frames: eight
# schedules were within noise of each other against the heuristic; this one had the best
# point estimate at the least work (docs/results/learning_curves.md).
description: TD3, small network, LayerNorm critics, 2-step returns, heuristic prior data (warm start, symmetric replay, TD3+BC 0.5).
network: {features: 256, hidden: [256, 128], critic_layer_norm: true}
optim: {actor_lr: 0.0001, critic_lr: 0.001}
loss: {gamma: 0.98, tau: 0.01, policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2, n_step: 2}
exploration: {sigma_init: 0.5, sigma_end: 0.05, annealing_frames: 30000}
replay: {size: 100000, batch_size: 256}
collector: {num_envs: 32, frames_per_batch: 256, init_random_frames: 0, updates_per_batch: 6}
prior: {source: heuristic, frames: 16384, ratio: 0.5, bc_alpha: 0.5, pretrain_updates: 500, pretrain_lr: 0.001}
