"""The paper reproduction: its experiment, results, figures, report, new shapes, optimizer
study and finalists. May import benchmarks.common, hprnnpb, nao_observe_env, hpcommon."""
