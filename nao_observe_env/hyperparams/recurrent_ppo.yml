# rl-zoo3 hyperparameters (one entry per tracking id; the long id reuses the first): sb3-contrib RecurrentPPO (an LSTM) on the plain observation.
#   python -m rl_zoo3.train --algo ppo_lstm --env NaoObserveTracking-v0 --gym-packages nao_observe_env \
#       --conf-file nao_observe_env/hyperparams/recurrent_ppo.yml
# `nao-observe train-tracker --algo recurrent_ppo --no-forward-model` reads this same file.
# The PPO settings of ppo.yml, the policy with a 64-unit LSTM (shared by actor and critic inputs).
# No VecNormalize: the observation is already scaled (u, v and flags in [0, 1], head angles in
# [-1, 1]); a VecNormalize pickle would not travel with the policy.
# PPO's minibatch of 256 too: chosen against 1024 on each id's development episodes
# (docs/results/design_notes.md, "recurrent_ppo's batch size").
NaoObserveTracking-v0: &tracking
  env_kwargs:
    vision: analytic
  n_envs: 2
  n_timesteps: !!float 4e5
  policy: MlpLstmPolicy
  policy_kwargs: "dict(net_arch=[64, 64], lstm_hidden_size=64)"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
NaoObserveTrackingLong-v0: *tracking
