name: paper_fig2
description: "Fig. 2: an obstacle on the leader's path; the robots pass it on different sides"
paper_figure: fig2
backend: kinematic
duration: 90.0
robots: {count: 3, max_speed: 0.5, max_turn_rate: 2.0}
formation: {shape: polygon, side: 1.0, pair_weight: 0.5, leader_weight: 1.0}
coordinator: {c0: 0.2}
path: {type: line, points: [[-2, 0], [6, 0]]}
tracker: {obstacle_distance: 0.6}
obstacles: [{at: [1.5, 0.0], radius: 0.2}]
recorder: {camera: follow}   # close enough to read each robot, and the close pass
