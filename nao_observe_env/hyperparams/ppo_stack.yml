# rl-zoo3 hyperparameters (one entry per tracking id; the long id reuses the first with its own K): PPO on the plain observation stacked over the last K steps.
#   python -m rl_zoo3.train --algo ppo --env NaoObserveTracking-v0 --gym-packages nao_observe_env \
#       --conf-file nao_observe_env/hyperparams/ppo_stack.yml
# `nao-observe train-tracker --algo ppo --frame-stack K --no-forward-model` reads this same file;
# K = frame_stack below unless --frame-stack says otherwise (rl-zoo3 stacks with VecFrameStack,
# zero-padded, newest last: the same vector as FrameStackObservation(padding_type='zero')).
# K was chosen for each id on its development episodes: 16 here, 8 on the long id
# (docs/results/design_notes.md, "ppo_stack's K"; FRAME_STACKS in nao_observe_env.policies.tracking).
# No VecNormalize: the observation is already scaled (u, v and flags in [0, 1], head angles in
# [-1, 1]); a VecNormalize pickle would not travel with the policy.
NaoObserveTracking-v0: &tracking
  env_kwargs:
    vision: analytic
  n_envs: 2
  n_timesteps: !!float 4e5
  policy: MlpPolicy
  frame_stack: 16
  policy_kwargs: "dict(net_arch=[64, 64])"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
NaoObserveTrackingLong-v0:
  <<: *tracking
  frame_stack: 8
