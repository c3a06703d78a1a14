#!/usr/bin/env bash
# One image hop, 640x400 bgr8 at 30 Hz: Rust->Rust (ros2-client) vs rclpy->rclpy, measured in the same run.
#   bench/image_hop.sh     (after launch_scripts/setup)
set -euo pipefail
. "$(dirname "$0")/../launch_scripts/env.sh"
cd "$PINCER_ROOT"
run_pair() {  # $1 domain, $2 pub cmd, $3 sub cmd
  export ROS_DOMAIN_ID=$1
  $3 > /tmp/pincer_hop_$1.json & local s=$!
  sleep 0.5; timeout 90 $2 >/dev/null 2>&1 || true
  wait $s; cat /tmp/pincer_hop_$1.json
}
R=$(run_pair 201 "$PINCER_BIN/image_hop pub" "$PINCER_BIN/image_hop sub" | tail -1)
P=$(run_pair 202 "python bench/image_hop.py pub" "python bench/image_hop.py sub" | tail -1)
echo "$R"; echo "$P"
python - "$R" "$P" <<'PY'
import json, sys
r, p = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(f"median: rust {r['median_ms']:.2f} ms, rclpy {p['median_ms']:.2f} ms, ratio {p['median_ms'] / r['median_ms']:.1f}x")
print(f"p99:    rust {r['p99_ms']:.2f} ms, rclpy {p['p99_ms']:.2f} ms, ratio {p['p99_ms'] / r['p99_ms']:.1f}x")
PY
