# rl-zoo3 hyperparameters (one entry per tracking id): SAC on the observation of ForwardModelObservation (the shipped forward model).
#   python -m rl_zoo3.train --algo sac --env NaoObserveTracking-v0 --gym-packages nao_observe_env \
#       --conf-file nao_observe_env/hyperparams/sac_forward.yml
# `nao-observe train-tracker --algo sac` (with the forward model, the default) reads this same file.
NaoObserveTracking-v0: &tracking
  env_kwargs:
    vision: analytic
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_starts: 1000
  buffer_size: 100000
  batch_size: 256
  gamma: 0.95
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  learning_rate: !!float 3e-4
  env_wrapper: nao_observe_env.wrappers.ForwardModelObservation
# The long id draws held-out family members: the wrapper's default is then the family model.
NaoObserveTrackingLong-v0: *tracking
