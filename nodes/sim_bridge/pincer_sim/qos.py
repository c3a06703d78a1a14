"""Subscription QoS chosen from a topic's publishers, as ros2cli's `topic echo` chooses it.

A best-effort reader of a reliable writer costs the writer memory in RustDDS 0.15.1: a reliable writer frees a
sample once every matched reader has acknowledged it, it counts best-effort readers too, and they never
acknowledge, so the writer keeps up to its max_samples (8192) samples (docs/faults.md, "Long runs"). A
subscriber that only watches a topic therefore asks for what the publishers offer: reliable when every
publisher is reliable, transient local when every one is.
"""
from __future__ import annotations


def matching_qos(publisher_profiles, depth: int = 10):
    """The rclpy QoSProfile (keep last `depth`) that matches every publisher QoS profile in
    `publisher_profiles` (e.g. `[i.qos_profile for i in node.get_publishers_info_by_topic(t)]`) with no
    reliability or durability the writers do not offer; best effort and volatile when there are none."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    profiles = list(publisher_profiles)
    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def topic_qos(node, topic: str, depth: int = 10):
    """`matching_qos` for the publishers of `topic` that the rclpy `node` sees on the graph now."""
    return matching_qos([i.qos_profile for i in node.get_publishers_info_by_topic(topic)], depth=depth)
