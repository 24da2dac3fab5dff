"""What the benchmarks share: reports, observation streams, the methods behind one interface,
seed and grid parsing. No argparse. May import hprnnpb, nao_observe_env, hpcommon."""
