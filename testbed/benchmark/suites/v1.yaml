# The frozen benchmark v1 (docs/benchmark.md): 8 transport tasks × 4 conditions, each cell 20 draws
# (nominal 5). Its suite_hash covers this file's content, the tasks' scenario files and the fault
# sets' code: change any of them and it is another benchmark.
name: v1
description: cooperative transport (carry, push, pass, swap) nominal, under the standard faults, a failed robot and degraded links
draws: 20
carry_over:                      # the task's leader speed and obstacle distance, kept by a switched-in law
  coordinator: [c0]
  tracker: [obstacle_distance, obstacle_brake]
tasks:
  carry_triangle: {scenario: carry_triangle}
  carry_square_obstacles: {scenario: carry_square_obstacles}
  carry_doorway: {scenario: carry_doorway}
  push_line: {scenario: push_line}
  push_turn: {scenario: push_turn}
  push_corridor: {scenario: push_corridor}
  paper_fig2: {scenario: paper_fig2}
  swap: {scenario: swap}
conditions:
  # no faults, no noise: trial s differs from trial 0 only where the seed enters the task (a planned
  # path's OMPL seed), so fewer draws tell as much
  nominal: {draws: 5}
  # the campaign's standard fault set (testbed.campaign.standard_faults), drawn per trial
  standard: {faults: standard}
  # one robot, drawn, fails for good at a time drawn in the middle third of the leader's traverse
  robot_fails: {faults: robot_fails}
  # every message 0.2 s late, 30 % lost in Gilbert–Elliott bursts of 10 messages on average
  degraded_links:
    set: {communication.delay: 0.2, communication.loss: 0.3, communication.model: gilbert_elliott,
          communication.burst: 10}
