#!/usr/bin/env python3
"""Cost of one hand-camera frame in the simulator: the render and the sensor noise, each against the
way it was done before, measured in the same run.

- render: the bridge's live camera renders with ER_NO_SEGMENTATION_MASK (no mask is published); the
  dataset generators still ask for pybullet's second, segmentation pass. A frame of a view where nothing
  moved reuses the last render (SceneConfig.render_reuse_tolerance): its cost against a render.
- noise: one random byte per channel through a 256-level Gaussian quantile table, against numpy's
  standard_normal for every channel; and the bridge's byte table (grey level and random byte to the noisy
  byte in one lookup) against the same quantile table in float32, with a check that both give the same bytes.

usage: bench/render_cost.py [--frames N] [--renderer egl|tiny] [--object NAME]
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "nodes", "sim_bridge"))
from pincer_sim.scene import Scene, SceneConfig, add_sensor_noise, sensor_noise  # noqa: E402


def float_path_with(rng, f, std):
    g = f + np.float32(0.5)
    g += sensor_noise(rng, f.shape, std)
    return np.clip(g, 0, 255).astype(np.uint8)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=30, help="frames per variant (default 30)")
    ap.add_argument("--renderer", default="egl", choices=["egl", "tiny"])
    ap.add_argument("--object", default="cylinder")
    a = ap.parse_args(argv)
    if a.frames < 3:
        ap.error("--frames must be at least 3")
    s = Scene(SceneConfig(renderer=a.renderer, render_reuse_tolerance=-1.0))   # every frame rendered
    s.reset(seed=1, obj=a.object)

    def median_ms(fn):
        ts = []
        for _ in range(a.frames + 2):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return float(np.median(ts[2:])) * 1e3   # the first two warm the renderer up

    noise_std = s.cfg.camera_noise_std
    s.cfg.camera_noise_std = 0.0
    rows = [("render with the segmentation pass", median_ms(lambda: s.render(segmentation=True))),
            ("render, image only (the bridge)", median_ms(lambda: s.render()))]
    s.cfg.camera_noise_std = noise_std
    s.cfg.render_reuse_tolerance = SceneConfig.render_reuse_tolerance
    reused = median_ms(lambda: s.render())   # nothing moves between these frames: all but the first reuse it
    s.cfg.render_reuse_tolerance = -1.0
    bgr = s.render()
    rng = np.random.default_rng(1)
    f = bgr.astype(np.float32)
    def float_path():  # the quantile table in float32, then clip and round back to bytes
        return float_path_with(rng, f, noise_std)

    rows += [("noise: standard_normal", median_ms(lambda: f + rng.standard_normal(f.shape, dtype=np.float32) * np.float32(noise_std))),
             ("noise: quantile table, float32", median_ms(float_path)),
             ("noise: byte table (the bridge)", median_ms(lambda: add_sensor_noise(rng, bgr, noise_std)))]
    same = np.array_equal(float_path_with(np.random.default_rng(5), f, noise_std), add_sensor_noise(np.random.default_rng(5), bgr, noise_std))
    for name, ms in rows:
        print(f"{name:36s} median {ms:6.1f} ms over {a.frames} frames ({a.renderer}, {s.camera.width}x{s.camera.height})")
    print(f"ratio render image-only / with segmentation: {rows[1][1] / rows[0][1]:.2f}")
    print(f"ratio noise quantile table / standard_normal: {rows[3][1] / rows[2][1]:.2f}")
    print(f"ratio noise byte table / float32 quantile table: {rows[4][1] / rows[3][1]:.2f} (same bytes: {same})")
    whole = median_ms(lambda: s.render())
    print(f"whole frame as the bridge renders it: {whole:.1f} ms; a frame that reuses the last render: {reused:.1f} ms "
          f"(ratio {reused / whole:.2f})")
    s.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
