agent:
  name: td3_small
  description: TD3, small network (feature extractor 256, MLP 256-128).
  network:
    features: 256
    hidden:
    - 256
    - 128
  optim:
    actor_lr: 0.0001
    critic_lr: 0.001
    weight_decay: 0.0
    grad_clip: 10.0
  loss:
    gamma: 0.98
    tau: 0.01
    policy_noise: 0.2
    noise_clip: 0.5
    policy_delay: 2
    reward_scale: 0.1
  exploration:
    sigma_init: 0.5
    sigma_end: 0.05
    annealing_frames: 30000
  replay:
    size: 100000
    batch_size: 256
  collector:
    num_envs: 32
    frames_per_batch: 256
    init_random_frames: 2048
    updates_per_batch: 48
    backend: direct
    num_collectors: 1
curriculum:
  name: paper
  description: easy -> +S1 -> +S2 -> +S3, cumulative, controlled count reduced.
  total_frames: 400000
  stages:
  - name: easy
    scenarios:
      paper_easy: 1.0
    overrides: {}
    promotion:
      metric: elimination_rate
      threshold: 0.95
      hold: 2
      frames: 60000
  - name: easy+s1
    scenarios:
      paper_easy: 0.3
      paper_s1: 0.7
    overrides:
      paper_easy:
      - commander.spawn.0.count=120
    promotion:
      metric: elimination_rate
      threshold: 0.9
      hold: 2
      frames: 160000
  - name: easy+s1+s2
    scenarios:
      paper_easy: 0.15
      paper_s1: 0.35
      paper_s2: 0.5
    overrides:
      paper_easy:
      - commander.spawn.0.count=90
    promotion:
      metric: elimination_rate
      threshold: 0.85
      hold: 2
      frames: 280000
  - name: all
    scenarios:
      paper_easy: 0.1
      paper_s1: 0.3
      paper_s2: 0.3
      paper_s3: 0.3
    overrides:
      paper_easy:
      - commander.spawn.0.count=60
    promotion:
      metric: elimination_rate
      threshold: null
      hold: 2
      frames: 400000
  eval_every_frames: 20000
  eval_episodes: 16
  gif_every_evals: 0
seed: 0
device: cpu
save_replay: true
checkpoint_every_frames: 20000
