# How launch_scripts/launch (and `trial --graph`) supervise the graph's processes (launch --help).
# A node that dies is started again after a back-off that doubles with each restart in the last minute
# (respawn_delay_s, 2x, 4x, ... up to respawn_delay_max_s); past max_restarts_per_minute, or with
# respawn false, its death stops the whole graph. `launch --no-respawn` stops the graph on any death.
defaults:
  respawn: true
  respawn_delay_s: 0.5
  respawn_delay_max_s: 4.0
  max_restarts_per_minute: 5
# A restarted sim_bridge comes back with a fresh scene (its YAML and --set values; run-time parameter sets are
# not carried over) and its clock carrying on from the newest /clock launch saw, so no node's clock runs back.
nodes: {}
