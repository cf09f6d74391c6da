#!/bin/sh
# End-to-end ATS episode (scenes/ats_scripted.toml): lbm_cpu + ibm + fish_body + ats + open_loop
# through the `rheo` executable. Skips (exit 77, reason printed) only when one of those plugins
# is not built. Checks: the episode ran without diverging, to its time limit or a termination;
# every step's reward is 1 / (1 + 18 d) of the distance the task logged (hand formula, REFERENCES
# §1); the fish actually moved under the torques.
# usage: ats_scripted_test.sh RHEO SCENE WORKDIR
set -u
rheo=$1
scene=$2
work=$3
listing=$("$rheo" plugins --json) || { echo "FAIL: rheo plugins --json failed"; exit 1; }
missing=""
for p in lbm_cpu ibm fish_body open_loop ats; do
  printf '%s' "$listing" | grep -q "\"name\": \"$p\"" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "SKIP: plugins not built:$missing (configure with RHEO_PLUGINS including lbm_cpu;ibm;fish_body;agents;tasks)"
  exit 77
fi
rm -rf "$work"
"$rheo" run "$scene" --out "$work" --quiet || { echo "FAIL: rheo run exited non-zero"; exit 1; }

# episodes.csv: one episode, not diverged, 10 steps or terminated.
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
  { n++; len = $col["length"]; term = $col["terminated"]; div = $col["diverged"]; ret = $col["return"] }
  END {
    if (n != 1) { print "FAIL: " n " episodes in episodes.csv, expected 1"; exit 1 }
    if (div != 0) { print "FAIL: the episode diverged"; exit 1 }
    if (!(len == 10 || term == 1)) { print "FAIL: length " len " without termination"; exit 1 }
    if (!(ret > 0 && ret <= len)) { print "FAIL: return " ret " outside (0, length]"; exit 1 }
    print "episode: length " len ", return " ret
  }' "$work/episodes.csv" || exit 1

# Trajectory: reward against 1 / (1 + 18 d) (relative 1e-9: the CSV keeps 12 digits), motion.
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i;
    if (!("info_d" in col) || !("reward" in col) || !("x" in col)) { print "FAIL: trajectory columns missing"; bad = 1; exit 1 }
    next }
  NR == 2 { x0 = $col["x"]; y0 = $col["y"]; next }
  { steps++; d = $col["info_d"]; r = $col["reward"]; want = 1 / (1 + 18 * d);
    if ((r - want) > 1e-9 * want || (want - r) > 1e-9 * want) { print "FAIL: step " steps ": reward " r " but 1/(1+18 d) = " want; bad = 1 }
    dx = $col["x"] - x0; dy = $col["y"] - y0; m = sqrt(dx * dx + dy * dy); if (m > moved) moved = m
    q = $col["joint_0"]; if (q < 0) q = -q; if (q > qmax) qmax = q }
  END {
    if (bad) exit 1
    if (steps < 1) { print "FAIL: no steps in the trajectory"; exit 1 }
    # 2 N m sine torques on a 0.32 m fish for up to 2 s: the head moves by centimetres and the
    # first joint swings by tenths of a radian; 1 mm and 0.01 rad only rule out a frozen body.
    if (moved < 1e-3) { print "FAIL: the head moved only " moved " m"; exit 1 }
    if (qmax < 0.01) { print "FAIL: joint 0 moved only " qmax " rad"; exit 1 }
    print "trajectory: " steps " steps, head moved up to " moved " m, |joint_0| up to " qmax " rad"
  }' "$work/trajectories/episode-0000.csv" || exit 1
echo "PASS"
