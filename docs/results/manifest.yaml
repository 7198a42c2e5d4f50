# The results manifest: every headline experiment, what runs it, on which seeds, where its data lives and
# which table it feeds. `python -m quadsbs.report run` runs what is missing on today's code (resuming);
# `python -m quadsbs.report tables` writes the tables from the data; `--check` fails on a table that differs
# from its data (CI runs it).

seeds:
  # Chosen on 2026-12-24, before any run on them; nothing is chosen on them (development uses seeds 0-49).
  headline: {start: 8000, count: 40, role: report}
  # Chosen on 2026-12-24, before any run on them: the terrain rows (each seed its own placement of the ground).
  terrain: {start: 8100, count: 20, role: report}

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

  terrain_slope_up_15:
    overrides: [scenario=flat, terrain=slope, terrain.angle=15]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  terrain_slope_down_15:
    overrides: [scenario=flat, terrain=slope, terrain.angle=-15]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  terrain_slope_across_15:
    overrides: [scenario=flat, terrain=slope, terrain.angle=15, terrain.across=true]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  terrain_blocks_4cm:
    overrides: [scenario=flat, terrain=blocks, terrain.height=0.04]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  terrain_stairs_up_8cm:
    overrides: [scenario=flat, terrain=stairs, terrain.rise=0.08]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  terrain_rough_12cm:
    overrides: [scenario=flat, terrain=rough, terrain.amplitude=0.12]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  perceptive_stairs_up_12cm:
    overrides: [scenario=flat, terrain=stairs, terrain.rise=0.12, command.vx=0.3, perception.enabled=true]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  perceptive_stairs_down_12cm:
    overrides: [scenario=flat, terrain=stairs, terrain.rise=-0.12, command.vx=0.3, perception.enabled=true]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  perceptive_blocks_10cm:
    overrides: [scenario=flat, terrain=blocks, terrain.height=0.1, command.vx=0.3, perception.enabled=true]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain
  perceptive_stones:
    overrides: [scenario=flat, terrain=stones, perception.enabled=true]
    controllers: [convex_mpc, naive, naive_adaptive_gn_observer]
    seeds: terrain

tables:
  # Rows: controllers; columns: experiments; a cell: successes / episodes and the 95 % Wilson interval.
  headline_robustness:
    files: [README.md, docs/results.md]
    columns: {"+-10": robustness_bound_10, "+-15": robustness_bound_15, "+-20": robustness_bound_20}
    rows: [naive_adaptive_gn_observer, convex_mpc_observer, naive]
  # Rows: experiments; columns: controllers.
  terrain:
    files: [README.md, docs/results_terrain.md]
    rows:
      "blind: slope 15 deg up": terrain_slope_up_15
      "blind: slope 15 deg down": terrain_slope_down_15
      "blind: slope 15 deg across": terrain_slope_across_15
      "blind: blocks up to 4 cm": terrain_blocks_4cm
      "blind: stairs 8 cm up": terrain_stairs_up_8cm
      "blind: rough ground, 12 cm largest height": terrain_rough_12cm
      "perceptive: stairs 12 cm up, 0.3 m/s": perceptive_stairs_up_12cm
      "perceptive: stairs 12 cm down, 0.3 m/s": perceptive_stairs_down_12cm
      "perceptive: blocks up to 10 cm, 0.3 m/s": perceptive_blocks_10cm
      "perceptive: stepping stones": perceptive_stones
    columns: [convex_mpc, naive, naive_adaptive_gn_observer]
