# @package _global_
# The out-of-the-box budget: 2 independent agents x 150 episodes (the env's 1000-step cap), then
# 10 evaluation episodes per start. An agent that learns makes ~90k agent-steps (the pair ~190k),
# ~9-10 min on 2 cores at ~330-350 agent-steps/s (docs/learning.md, "Choosing the default").
# A 500-step cap would bound the time, but it cuts the early episodes that would have reached
# home, and then the agents learnt less (trials D0, D1 against D2).
episodes: 150
runs: 2
eval:
  episodes: 10
