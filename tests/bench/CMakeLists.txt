# Accuracy benchmarks (not Google Benchmark): one folder per benchmark.
nerfvins_add_subdirs(paper_eval)
