"""camera_ingest fed malformed frames by the test over DDS: each is reported on /diagnostics, the next good one forwarded."""

from conftest import start_graph


def test_bad_frames_reported_and_good_frame_forwarded(domain, probe):
    from sensor_msgs.msg import Image, CameraInfo
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import qos_profile_sensor_data

    g = start_graph(["camera_ingest"], overrides=[("camera_ingest", "use_sim_time:=false")])
    try:
        diags, out = [], []
        probe.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(m.status), 50)
        probe.node.create_subscription(Image, "/pincer/camera/image", lambda m: out.append(m), qos_profile_sensor_data)
        pimg = probe.node.create_publisher(Image, "/cameras/right_hand_camera/image_raw", qos_profile_sensor_data)
        pinfo = probe.node.create_publisher(CameraInfo, "/cameras/right_hand_camera/camera_info", qos_profile_sensor_data)
        assert probe.spin(15, lambda: pimg.get_subscription_count() > 0 and pinfo.get_subscription_count() > 0)
        probe.spin(0.5)
        w, h = 64, 40

        def frame(sec, encoding="bgr8", step=w * 3, width=w, height=h, nbytes=None):
            st = Clock().clock
            st.sec = sec
            ci = CameraInfo(width=w, height=h, distortion_model="plumb_bob")
            ci.header.stamp, ci.header.frame_id = st, "right_hand_camera_optical"
            ci.k = [50.0, 0.0, 32.0, 0.0, 50.0, 20.0, 0.0, 0.0, 1.0]
            im = Image(width=width, height=height, encoding=encoding, step=step)
            im.header = ci.header
            im.data = bytes([sec % 256]) * (step * height if nbytes is None else nbytes)
            pinfo.publish(ci)
            probe.spin(0.05)
            pimg.publish(im)
            probe.spin(0.4)

        frame(1)                                    # good
        frame(2, step=w * 3 - 1)                    # wrong step
        frame(3, width=0, height=0, step=0)         # zero size
        frame(4, encoding="yuv422", step=w * 2)     # unknown encoding
        frame(5)                                    # good again
        probe.spin(3, lambda: len(out) >= 2)
        reasons = {kv.value for s in diags for kv in s.values if kv.key == "reason"}
        assert {"size_step", "zero_size", "encoding"} <= reasons, [(s.message) for s in diags]
        assert [m.header.stamp.sec for m in out] == [1, 5]
        assert out[-1].data[0] == 5 and out[-1].width == w and out[-1].encoding == "bgr8"
        assert not g.dead(), "camera_ingest must keep running"
        # the periodic summary counts them
        probe.spin(2.5, lambda: any(kv.key == "rejected" and kv.value == "3" for s in diags for kv in s.values))
        assert any(kv.key == "rejected" and kv.value == "3" for s in diags for kv in s.values)
    finally:
        g.stop()
