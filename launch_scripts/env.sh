# Sourced by every Pincer script: paths, the Python venv, DDS settings. Safe to source twice.
PINCER_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PINCER_ROOT
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/pincer/target}"   # shared across clones
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-2}"
export PINCER_VENV="${PINCER_VENV:-$PINCER_ROOT/.venv}"
export PINCER_BIN="${PINCER_BIN:-$CARGO_TARGET_DIR/release}"   # the node binaries; set it to run another build
export ROS_DISTRO=kilted
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export PINCER_DDS_NETWORK="${PINCER_DDS_NETWORK:-loopback}"
# Python (Fast DDS) participants: on loopback only, like the Rust nodes, with 4 MB socket buffers
# (config/fastdds_loopback.xml; docs/graph.md says why); on every interface, the built-in transports with
# bigger socket buffers, which Python subscribers to large topics need (ARCHITECTURE.md field notes).
if [ "$PINCER_DDS_NETWORK" = loopback ]; then
  export FASTDDS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE:-$PINCER_ROOT/config/fastdds_loopback.xml}"
  unset FASTDDS_BUILTIN_TRANSPORTS
else
  export FASTDDS_BUILTIN_TRANSPORTS="${FASTDDS_BUILTIN_TRANSPORTS:-DEFAULT?sockets_size=4194304}"
fi
export PYTHONPATH="$PINCER_ROOT/nodes/sim_bridge:$PINCER_ROOT/launch_scripts${PYTHONPATH:+:$PYTHONPATH}"
if [ -f "$PINCER_VENV/bin/activate" ]; then
  # shellcheck disable=SC1091
  VIRTUAL_ENV_DISABLE_PROMPT=1 . "$PINCER_VENV/bin/activate"
fi
