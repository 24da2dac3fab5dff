# rl-zoo3 hyperparameters (one entry per tracking id): PPO on the observation of ForwardModelObservation (the shipped forward model).
#   python -m rl_zoo3.train --algo ppo --env NaoObserveTracking-v0 --gym-packages nao_observe_env \
#       --conf-file nao_observe_env/hyperparams/ppo_forward.yml
# `nao-observe train-tracker --algo ppo` (with the forward model, the default) reads this same file.
# No VecNormalize: the observation is already scaled (u, v and flags in [0, 1], head angles in
# [-1, 1]); a VecNormalize pickle would not travel with the policy.
NaoObserveTracking-v0: &tracking
  env_kwargs:
    vision: analytic
  n_envs: 2
  n_timesteps: !!float 4e5
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[64, 64])"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  env_wrapper: nao_observe_env.wrappers.ForwardModelObservation
# The long id draws held-out family members: the wrapper's default is then the family model.
NaoObserveTrackingLong-v0: *tracking
