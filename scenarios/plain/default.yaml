# The default scenario for the plain-Python loop (`lidar-esc simulate`): model-guided ESC as the
# robot ran it, on the wooden door, while the ND filter steps OD 0 -> 0.6 -> 1.3 -> 1.9. Its
# code looks the EI up once and then ignores it; `method: algorithm1` re-initializes through
# the look-up at each EI change (the thesis text's switching).
method: thesis-deployed     # thesis-deployed | algorithm1 | esc-only | no-lookup | improved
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
