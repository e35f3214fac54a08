# v1-lite: the cells of v1 (same tasks, conditions and controllers) with 2 draws (nominal 1) and
# shorter paths where the task keeps its character, for a smoke run of every cell in minutes.
# Its numbers are not v1's: it is another suite (another suite_hash).
name: v1-lite
description: v1's cells with few draws and shorter paths, a smoke run
draws: 2
carry_over:
  coordinator: [c0]
  tracker: [obstacle_distance, obstacle_brake]
tasks:
  carry_triangle:
    scenario: carry_triangle
    set: {path.points: [[0, 0], [2.5, 0], [2.5, 2], [5, 2]], path.corner_radius: 1.0, duration: 60}
  carry_square_obstacles:      # the straight leg past the first two obstacles
    scenario: carry_square_obstacles
    set: {path.points: [[0, 0], [5, 0]], obstacles: [{at: [2.5, 1.6], radius: 0.25}, {at: [4.0, -1.6], radius: 0.25}],
          duration: 60}
  carry_doorway: {scenario: carry_doorway}      # the doorway is the task: as in v1
  push_line:
    scenario: push_line
    set: {path.points: [[0, 0], [2.5, 0]], duration: 40}
  push_turn:
    scenario: push_turn
    set: {path.points: [[0, 0], [1.5, 0], [1.5, 2]], path.corner_radius: 1.5, duration: 60}
  push_corridor: {scenario: push_corridor}      # the corridor is the task: as in v1
  paper_fig2: {scenario: paper_fig2}            # kinematic, cheap: as in v1
  swap: {scenario: swap}
conditions:
  nominal: {draws: 1}
  standard: {faults: standard}
  robot_fails: {faults: robot_fails}
  degraded_links:
    set: {communication.delay: 0.2, communication.loss: 0.3, communication.model: gilbert_elliott,
          communication.burst: 10}
