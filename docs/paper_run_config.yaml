agent:
  name: td3
  description: TD3, paper network (feature extractor 1024, MLP 500-300-100).
  network:
    features: 1024
    hidden:
    - 500
    - 300
    - 100
  optim:
    actor_lr: 0.0001
    critic_lr: 0.0005
    weight_decay: 0.0
    grad_clip: 10.0
  loss:
    gamma: 0.98
    tau: 0.005
    policy_noise: 0.2
    noise_clip: 0.5
    policy_delay: 2
    reward_scale: 0.1
  exploration:
    sigma_init: 0.4
    sigma_end: 0.05
    annealing_frames: 200000
  replay:
    size: 200000
    batch_size: 256
  collector:
    num_envs: 32
    frames_per_batch: 256
    init_random_frames: 4096
    updates_per_batch: 16
    backend: direct
    num_collectors: 1
curriculum:
  name: paper
  description: easy -> +S1 -> +S2 -> +S3, cumulative, controlled count reduced.
  total_frames: 120000
  stages:
  - name: easy
    scenarios:
      paper_easy: 1.0
    overrides: {}
    promotion:
      metric: elimination_rate
      threshold: 0.95
      hold: 2
      frames: 20000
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
      frames: 50000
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
      frames: 85000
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
      frames: 120000
  eval_every_frames: 10000
  eval_episodes: 16
  gif_every_evals: 0
seed: 0
device: cpu
save_replay: true
checkpoint_every_frames: 20000
