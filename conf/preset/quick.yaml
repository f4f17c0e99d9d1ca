# @package _global_
# A smoke run that finishes in a few minutes on 2 cores: 2 agents x 40 episodes (too few to learn
# to home). `tuning=table1 preset=quick` is what bare homing-train ran before the default learnt.
episodes: 40
runs: 2
eval:
  episodes: 10
