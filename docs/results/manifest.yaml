# The results manifest: every headline experiment, what runs it, on which seeds, where its data lives and
# which table it feeds. `python -m quadsbs.report run` runs what is missing on today's code (resuming);
# `python -m quadsbs.report tables` writes the tables from the data; `--check` fails on a table that differs
# from its data (CI runs it).

seeds:
  # Chosen on 2026-12-24, before any run on them; nothing is chosen on them (development uses seeds 0-49).
  headline: {start: 8000, count: 40, role: report}
  # Chosen on 2026-12-24, before any run on them: the terrain rows (each seed its own placement of the ground).
  terrain: {start: 8100, count: 20, role: report}
  # Chosen on 2026-12-24, before any run on them: the paper's Table I under its code's protocol.
  table1: {start: 8200, count: 50, role: report}
  # Chosen on 2026-12-24, before any run on them: every robot at +-10 scaled (not yet run: 17 kernel compiles
  # and 1,020 episodes; not timed, estimated at 1.5-2 hours on 2 cores).
  robots: {start: 8300, count: 20, role: report}

experiments:
  robustness_bound_10:
    overrides: [scenario=random_wrench_20, scenario.random_wrench.bound=10]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer]
    seeds: headline
  robustness_bound_15:
    overrides: [scenario=random_wrench_20, scenario.random_wrench.bound=15]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer]
    seeds: headline
  robustness_bound_20:
    overrides: [scenario=random_wrench_20]
    controllers: [naive_adaptive_gn_observer, convex_mpc_observer, naive]
    seeds: headline

  # The paper's Table I under the protocol of its code (+-18 N / N m, no vertical force, torques about the
  # body axes, holds of 2-6 s, 4 s episodes): docs/results.md.
  paper_table1:
    overrides: [scenario=random_wrench_paper]
    controllers: [convex_mpc, naive, naive_adaptive, convex_mpc_observer, naive_adaptive_gn_observer]
    seeds: table1

  # Every robot at aliengo's +-10 N / N m scaled by mass and size, at 0.5 m/s Froude-scaled (the speed from
  # the robot's similarity: 0.5 x sqrt(leg length / 0.5 m)): docs/results.md, "Every robot".
  robot_solo12:
    overrides: [robot=solo12, scenario=random_wrench_10_scaled, command.vx=0.403]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_mini_cheetah:
    overrides: [robot=mini_cheetah, scenario=random_wrench_10_scaled, command.vx=0.441]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_go1:
    overrides: [robot=go1, scenario=random_wrench_10_scaled, command.vx=0.462]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_a1:
    overrides: [robot=a1, scenario=random_wrench_10_scaled, command.vx=0.447]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_go2:
    overrides: [robot=go2, scenario=random_wrench_10_scaled, command.vx=0.462]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_aliengo:
    overrides: [robot=aliengo, scenario=random_wrench_10_scaled, command.vx=0.5]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_laikago:
    overrides: [robot=laikago, scenario=random_wrench_10_scaled, command.vx=0.5]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_anymal_b:
    overrides: [robot=anymal_b, scenario=random_wrench_10_scaled, command.vx=0.552]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_a2:
    overrides: [robot=a2, scenario=random_wrench_10_scaled, command.vx=0.524]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_spot:
    overrides: [robot=spot, scenario=random_wrench_10_scaled, command.vx=0.573]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_anymal_c:
    overrides: [robot=anymal_c, scenario=random_wrench_10_scaled, command.vx=0.571]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_b1:
    overrides: [robot=b1, scenario=random_wrench_10_scaled, command.vx=0.592]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_pegasus:
    overrides: [robot=pegasus, scenario=random_wrench_10_scaled, command.vx=0.65]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_b2:
    overrides: [robot=b2, scenario=random_wrench_10_scaled, command.vx=0.592]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_hyq:
    overrides: [robot=hyq, scenario=random_wrench_10_scaled, command.vx=0.59]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_hyqreal1:
    overrides: [robot=hyqreal1, scenario=random_wrench_10_scaled, command.vx=0.608]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots
  robot_hyqreal2:
    overrides: [robot=hyqreal2, scenario=random_wrench_10_scaled, command.vx=0.61]
    controllers: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
    seeds: robots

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
  paper_table1:
    files: [docs/results.md]
    columns: {"the paper's protocol, +-18": paper_table1}
    rows: [convex_mpc, naive, naive_adaptive, convex_mpc_observer, naive_adaptive_gn_observer]
  # Rows: experiments; columns: controllers.
  robots:
    files: [docs/robots.md, docs/results.md]
    rows:
      "solo12": robot_solo12
      "mini_cheetah": robot_mini_cheetah
      "go1": robot_go1
      "a1": robot_a1
      "go2": robot_go2
      "aliengo": robot_aliengo
      "laikago": robot_laikago
      "anymal_b": robot_anymal_b
      "a2": robot_a2
      "spot": robot_spot
      "anymal_c": robot_anymal_c
      "b1": robot_b1
      "pegasus": robot_pegasus
      "b2": robot_b2
      "hyq": robot_hyq
      "hyqreal1": robot_hyqreal1
      "hyqreal2": robot_hyqreal2
    columns: [naive_adaptive_gn_observer, convex_mpc, convex_mpc_observer]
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
