# @package _global_
# The out-of-the-box budget: 2 independent agents x 150 episodes (the env's 1000-step cap), then
# 10 evaluation episodes per start of the better agent (tuning=default's eval.theta=best). A
# default run makes ~160k-195k agent-steps: ~5 min of training at ~600 agent-steps/s, ~8-10 min
# at the 330 measured before the loop's speed-up (docs/learning.md, "Choosing the default").
# A 500-step cap would bound the time, but it cuts the early episodes that would have reached
# home, and then the agents learnt less (trials D0, D1 against D2).
episodes: 150
runs: 2
eval:
  episodes: 10
