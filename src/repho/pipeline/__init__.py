"""pipeline: one run (replay, train, recover, evaluate) and batches of runs; knows about run folders."""
