# The Follow-Bench paper's claims about its planners, each with a machine-checkable test
# (followbench.bench.claims documents the tests). `fb report --results` computes every verdict
# from our episodes, per compat mode; nothing here states a verdict. Section names refer to the
# paper's LaTeX source (sec:expAverage "Performance under Different Scenarios", sec:expDensity
# "Performance under Different Environmental Settings"). `why` links the page (relative to
# docs/results.md) where the measured mechanism behind a verdict that differs from the paper's in
# both modes is written up (docs/results-why.md).

- id: mpc-family-best-sr
  claim: The MPC family (MPC, MPC w/ Traj., MPC w/ DS.) has a higher SR than every other planner, over all Table V scenarios
  quote: "Overall, MPC-based planners (MPC, MPC w/ Traj., and MPC w/ DS.) achieve superior performance in terms of SR compared to the other methods (SFM, DWA, DWA w/ Traj., BSO-HFC and RL-based)."
  where: sec:expAverage, Fig. expAverage
  suite: paper-table5
  test: better
  metric: sr
  a: {planner: [mpc, mpc-traj, mpc-ds]}
  b: {planner: [sfm, dwa, dwa-traj, bso-hfc, rl]}
  why: results-why.md#bso-hfc-ties-the-mpc-family-on-sr

- id: mpc-family-best-tintperson-tvr
  claim: The MPC family has a higher TinTPerson and TVR than every other planner
  quote: "This also explains why MPC-based planners outperform others on TinTPerson and TVR"
  where: sec:expAverage, Fig. expAverage
  suite: paper-table5
  test: better
  metric: [tin_tperson, tvr]
  a: {planner: [mpc, mpc-traj, mpc-ds]}
  b: {planner: [sfm, dwa, dwa-traj, bso-hfc, rl]}
  why: results-why.md#the-mpc-family-trails-its-following-pose

- id: mpc-traj-best-dynamic-layout
  claim: MPC w/ Traj. has the highest SR, ASR and TVR in the Dynamic and in the Layout scenarios
  quote: "Among these, the MPC w/ Traj. planner achieves the highest SR, ASR, and TVR across both Dynamic and Layout scenarios"
  where: sec:expAverage, Fig. expAverage
  suite: paper-table5
  where_rows: {family: [crowd, layout]}
  per: [family]
  test: better
  metric: [sr, asr, tvr]
  a: {planner: mpc-traj}
  b: {planner: [sfm, dwa, dwa-traj, mpc, mpc-ds, bso-hfc, rl]}
  why: results-why.md#mpc-w-traj-in-dynamic-and-layout

- id: mpc-traj-weaker-trajectories
  claim: In the Target Trajectory scenes MPC w/ Traj. has a lower SR than MPC and MPC w/ DS.
  quote: "However, this braking tendency leads to reduced performance in the Trajectories scenario, as certain target paths involve sharp turns (e.g., L-turns and two-triangle patterns) that demand rapid adaptation to a safe following position rather than stopping."
  where: sec:expAverage, Fig. expAverage
  suite: trajectories
  test: better
  direction: lower
  metric: sr
  a: {planner: mpc-traj}
  b: {planner: [mpc, mpc-ds]}
  note: The trajectories suite has one seed per scene and following mode (16 episodes per planner), as the release ran it, so only large differences can be significant.

- id: mpc-ds-close-to-mpc
  claim: MPC w/ DS. and MPC have nearly identical SR and ASR in the Dynamic and in the Layout scenarios (within 5 points, our margin)
  quote: "We also observe that MPC w/ DS. performs comparably to the standalone MPC planner across all scenarios. A noteworthy finding is that their SR and ASR are nearly identical in both the Dynamic and Layout scenarios"
  where: sec:expAverage
  suite: paper-table5
  where_rows: {family: [crowd, layout]}
  per: [family]
  test: close
  margin: 5
  metric: [sr, asr]
  a: {planner: mpc-ds}
  b: {planner: mpc}
  note: The paper gives no margin for "nearly identical"; 5 percentage points is ours.
  why: planners-mpc.md#the-papers-table-tabcistats

- id: back-beats-side
  claim: Back following has a higher SR, ASR and TVR than side following, for every planner, in the Dynamic and Layout dimensions
  quote: "In Dynamic and Layout scenarios, back-following consistently outperforms side-following across all planners and metrics."
  where: sec:expDensity, Fig. expHumanOccupancy
  suite: [dynamic-h, layout-h, layout-o]
  per: [planner]
  test: better
  metric: [sr, asr, tvr]
  a: {follow: back}
  b: {follow: side}

- id: sr-falls-with-density-dynamic
  claim: SR falls as the number of humans grows (Dynamic (H)), for every planner and following mode
  quote: "Planner performance degrades with increasing human density, as frequent pedestrian interactions produce less predictable trajectories and reduce available free space"
  where: sec:expDensity, Fig. expHumanOccupancy
  suite: dynamic-h
  per: [planner, follow]
  test: trend
  var: humans
  direction: decreasing
  metric: sr

- id: sr-falls-with-density-layout
  claim: SR falls over the four human-number levels of Layout (H), for every planner and following mode
  quote: "Planner performance degrades with increasing human density, as frequent pedestrian interactions produce less predictable trajectories and reduce available free space"
  where: sec:expDensity, Fig. expHumanOccupancy
  suite: layout-h
  per: [planner, follow]
  test: trend
  var: level
  direction: decreasing
  metric: sr

- id: sr-falls-with-occupancy
  claim: SR falls over the four occupancy levels of Layout (O) (narrower passages, more obstacles), for every planner and following mode
  quote: "A similar trend is observed in Layout (O): narrower passageways or higher obstacle counts effectively reduce navigable space, analogous to the effect of increased human density."
  where: sec:expDensity, Fig. expHumanOccupancy
  suite: layout-o
  per: [planner, follow]
  test: trend
  var: level
  direction: decreasing
  metric: sr

- id: side-under-30
  claim: Side following stays under 30 % SR in every occupancy condition (Layout (O) level), for every planner
  quote: "Consequently, side-following consistently underperforms, with success rates falling below 30% across all occupancy conditions."
  where: sec:expDensity, Fig. expHumanOccupancy
  suite: layout-o
  where_rows: {follow: side}
  per: [planner, level]
  test: below
  threshold: 30
  metric: sr
  why: results-why.md#side-following-above-30--in-layout-o-the-released-planners

- id: distance-hurts-layout-f
  claim: In Layout (F), following at 1.0 m and at 2.0-2.5 m gives the MPC family a lower SR than at 1.5 m
  quote: "Overall, both overly close (1.0 m) and overly distant (2.0 m or 2.5 m) following distances degrade the performance of the top-performing planners (e.g., MPC-based, MPC w/ Traj., and MPC w/ DS.) across different environmental layouts (Layout (F))."
  where: sec:expDensity, Fig. expFollowDist
  suite: layout-f
  where_rows: {planner: [mpc, mpc-traj, mpc-ds]}
  per: [planner]
  test: better
  metric: sr
  a: {distance: 1.5}
  b: {distance: [1.0, 2.0, 2.5]}

- id: mpc-traj-worse-off-1.5
  claim: At 1.0, 2.0 and 2.5 m MPC w/ Traj. has a lower SR than MPC and MPC w/ DS. (Dynamic (F) and Layout (F))
  quote: "Another notable observation from Fig. expFollowDist is that MPC w/ Traj. performs worse than MPC-based and MPC w/ DS. when the following distance is 1.0, 2.0, or 2.5 m."
  where: sec:expDensity, Fig. expFollowDist
  suite: [dynamic-f, layout-f]
  where_rows: {distance: [1.0, 2.0, 2.5]}
  per: [distance]
  test: better
  direction: lower
  metric: sr
  a: {planner: mpc-traj}
  b: {planner: [mpc, mpc-ds]}
  why: results-why.md#mpc-w-traj-at-10-m-in-released-mode-the-same-03-m

- id: cistats-mpc-traj-best
  claim: In both tab:ciStats scenes MPC w/ Traj. has a higher SR and TinTPerson than MPC and MPC w/ DS.
  quote: "MPC w/ Traj. achieves the highest SR and TinTPerson in both scenarios (e.g., 52% SR and 45.7% TinTPerson in Perpendicular Crossing, 52% SR and 49.6% TinTPerson in Cluttered Space), confirming its advantage in maintaining target proximity."
  where: sec:expAverage, tab:ciStats
  suite: paper-cistats
  per: [scenario]
  test: better
  metric: [sr, tin_tperson]
  a: {planner: mpc-traj}
  b: {planner: [mpc, mpc-ds]}
  why: results-why.md#mpc-w-trajs-reference-03-m-beyond-the-following-distance

- id: cistats-mpc-traj-jerk
  claim: In both tab:ciStats scenes MPC w/ Traj. has a higher jerk than MPC and MPC w/ DS.
  quote: "However, this comes at the cost of notably higher Jerk (28.96 and 25.39 m/s^3, respectively) compared to MPC and MPC w/ DS. (≈20–24 m/s^3), attributable to the braking behavior triggered by trajectory uncertainty."
  where: sec:expAverage, tab:ciStats
  suite: paper-cistats
  per: [scenario]
  test: better
  metric: jerk
  a: {planner: mpc-traj}
  b: {planner: [mpc, mpc-ds]}
  why: results-why.md#mpc-w-traj-turned-round-at-a-stopped-target

- id: cistats-numbers
  claim: Our tab:ciStats numbers (SR, TinTPerson, Jerk of the MPC family) match the paper's
  quote: "Table ciStats reports the mean ± standard deviation of TinTPerson and Jerk for the three MPC-based planners in two representative scenarios."
  where: tab:ciStats
  suite: paper-cistats
  test: paper
  metric: [sr, tin_tperson, jerk]
  why: results-why.md#tabcistats-numbers
