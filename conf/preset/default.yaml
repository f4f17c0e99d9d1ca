# @package _global_
# The out-of-the-box budget: 2 independent agents x 150 episodes (the env's 1000-step cap), then
# 10 evaluation episodes per start of the better agent (tuning=default's eval.theta=best) and its
# 100-start catchment grid. A default run makes ~160k-195k agent-steps: 8-13 min in all on a
# fresh clone of 0.3.0 on 2 cores with another job beside it, the grid about a minute of it.
# A 500-step cap would bound the time, but it cuts the early episodes that would have reached
# home, and then the agents learnt less (trials D0, D1 against D2).
episodes: 150
runs: 2
eval:
  episodes: 10
