# The results manifest: every headline experiment, what runs it, on which seeds, where its data lives and
# which table it feeds. `python -m quadsbs.report run` runs what is missing on today's code (resuming);
# `python -m quadsbs.report tables` writes the tables from the data; `--check` fails on a table that differs
# from its data (CI runs it).

seeds:
  # Chosen on 2026-12-24, before any run on them; nothing is chosen on them (development uses seeds 0-49).
  headline: {start: 8000, count: 40, role: report}

experiments:
  robustness_bound_10:
    overrides: [scenario=random_wrench_20, scenario.random_wrench_bound=10]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer]
    seeds: headline
  robustness_bound_15:
    overrides: [scenario=random_wrench_20, scenario.random_wrench_bound=15]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer]
    seeds: headline
  robustness_bound_20:
    overrides: [scenario=random_wrench_20]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer, naive]
    seeds: headline

tables:
  # Rows: controllers; columns: experiments; a cell: successes / episodes and the 95 % Wilson interval.
  headline_robustness:
    files: [README.md, docs/results.md]
    columns: {"+-10": robustness_bound_10, "+-15": robustness_bound_15, "+-20": robustness_bound_20}
    rows: [naive_adaptive_gn_observer, convex_mpc_observer, naive]
