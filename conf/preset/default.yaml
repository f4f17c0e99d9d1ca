# @package _global_
# The out-of-the-box budget: 2 independent agents x 150 episodes, each capped at 500 steps,
# then 10 evaluation episodes per start. At most 2 x 150 x 500 = 150k agent-steps of training
# (about 110k once the agents learn), so a run that learns takes ~6 min on 2 quiet cores at
# ~350 agent-steps/s, and even one that never homes stays under ~8 min (docs/learning.md,
# "Choosing the default"). 500 steps is still ~3x the scripted route's 162.
episodes: 150
runs: 2
env:
  kwargs:
    max_episode_steps: 500
eval:
  episodes: 10
