# @package _global_
# No tuning on top: the schema's defaults and the env config's own settings. The env configs
# with settings of their own (MountainCar, CartPole, the pose oracle) choose it themselves.
