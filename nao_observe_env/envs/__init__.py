"""The Gymnasium env, its settings, its checker and the registration of its ids. May import:
nao_observe_env.geometry, .sim, .vision, hpcommon (and gymnasium)."""
