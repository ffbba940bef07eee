# The default scenario for the plain-Python loop (`lidar-esc simulate`): model-guided ESC with
# the thesis text's switching (Algorithm 1), on the wooden door, while the ND filter steps
# OD 0 -> 0.6 -> 1.3 -> 1.9. One run shows the EI switching and the ESC re-converging at each
# environment (the robot's deployed code, thesis-deployed, ignores EI once its ESC runs).
method: algorithm1          # thesis-deployed | algorithm1 | esc-only | no-lookup | improved
cost: deployed              # deployed | eq5.1
target: wooden_door
od: 0.0
start_range_m: 2.5
duration_s: 240
seed: 1
events:
  - {t: 60, od: 0.6}
  - {t: 120, od: 1.3}
  - {t: 180, od: 1.9}
