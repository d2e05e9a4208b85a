# TD3 commander with the paper's network: a 1024-unit feature extractor, then 500-300-100.
description: TD3, paper network (feature extractor 1024, MLP 500-300-100).
network: {features: 1024, hidden: [500, 300, 100]}
optim: {actor_lr: 0.0001, critic_lr: 0.0005}
loss: {gamma: 0.98, tau: 0.005, policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2}
exploration: {sigma_init: 0.4, sigma_end: 0.05, annealing_frames: 200000}
replay: {size: 200000, batch_size: 256}
collector: {num_envs: 32, frames_per_batch: 256, init_random_frames: 4096, updates_per_batch: 64}
