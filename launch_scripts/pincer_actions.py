"""ROS 2 action calls from rclpy for Pincer's scripts and tests: send a goal, collect its feedback, wait
for the result, all bounded (the caller's node is spun by `spinner.spin(seconds, until)`)."""


class ActionFailed(RuntimeError):
    pass


def call_action(spinner, client, goal, timeout=60.0, feedback=None, answer_timeout=30.0):
    """Sends `goal` on the rclpy ActionClient `client`; returns (status, result). Raises ActionFailed when the
    goal is not answered, is rejected (status None then), or has no result within `timeout` s (the goal is
    cancelled then). `feedback` gets each feedback message's `feedback` field."""
    if not spinner.spin(answer_timeout, client.server_is_ready):
        raise ActionFailed(f"no server for the action {client._action_name}")
    send = client.send_goal_async(goal, feedback_callback=(lambda m: feedback(m.feedback)) if feedback else None)
    if not spinner.spin(answer_timeout, send.done):
        raise ActionFailed("the goal was not answered")
    gh = send.result()
    if not gh.accepted:
        raise ActionFailed("the goal was rejected")
    res = gh.get_result_async()
    if not spinner.spin(timeout, res.done):
        gh.cancel_goal_async()
        spinner.spin(5.0, res.done)
        raise ActionFailed(f"no result within {timeout:.0f} s (cancelled)")
    return res.result().status, res.result().result
