"""Recording data sets, pretraining forward models and training tracking policies. May import
all of nao_observe_env, hprnnpb and hpcommon."""
