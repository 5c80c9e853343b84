# The Follow-Bench paper's published numbers that our results page sets beside ours.
# tab:ciStats (Sec. "Performance under Different Scenarios"): back following at 1.5 m, 100 trials
# per scene; SR in %, TinTPerson (%) and Jerk (m/s^3) as [mean, std]. The paper reports only the
# MPC family there. planTime (tab:planTime): mean and "variance" (as the paper labels it), ms,
# on an Intel i9-12900K.
names:
  sfm: SFM
  dwa: DWA
  dwa-traj: DWA w/ Traj.
  mpc: MPC
  mpc-traj: MPC w/ Traj.
  mpc-ds: MPC w/ DS.
  bso-hfc: BSO-HFC
  rl: RL-based
cistats:
  - {planner: mpc, scene: perpendicular, n: 100, sr: 47.0, tin_tperson: [41.2, 34.9], jerk: [23.96, 11.03]}
  - {planner: mpc-traj, scene: perpendicular, n: 100, sr: 52.0, tin_tperson: [45.7, 37.4], jerk: [28.96, 14.62]}
  - {planner: mpc-ds, scene: perpendicular, n: 100, sr: 51.0, tin_tperson: [44.1, 34.8], jerk: [23.66, 11.71]}
  - {planner: mpc, scene: cluttered, n: 100, sr: 44.0, tin_tperson: [36.0, 23.8], jerk: [19.63, 6.51]}
  - {planner: mpc-traj, scene: cluttered, n: 100, sr: 52.0, tin_tperson: [49.6, 31.1], jerk: [25.39, 10.49]}
  - {planner: mpc-ds, scene: cluttered, n: 100, sr: 45.0, tin_tperson: [36.0, 24.1], jerk: [19.94, 7.16]}
plan_time_ms:
  mpc: [48.4, 37.1]
  mpc-traj: [94.0, 74.8]
  mpc-ds: [48.1, 37.1]
  sfm: [0.1, 0.0]
  dwa: [3.3, 2.1]
  dwa-traj: [11.5, 7.1]
  bso-hfc: [19.76, 32.3]
  rl: [73.3, 75.4]
