# grasp_point: shape-context features of 10x10 px patches scored by a learned classifier (nodes/grasp_point).
# classifier, top_k and consensus_k may be set while the node runs (`param set`); they apply from the next frame.
grasp_point:
  ros__parameters:
    use_sim_time: true
    model_dir: config/grasp_point     # lr.json, svm.json + svm.yml, and the compact-footprint models lr_compact.json, svm_compact.* (pincer_grasp_point train writes them)
    classifier: svm                   # svm | lr
    top_k: 5                          # candidates published per frame, best first
    consensus_k: 5                    # the grasp pixel is the mean of this many best candidates' pixels
    diagnostics_period_s: 1.0
