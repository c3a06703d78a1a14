# A stage transition of a grasp trial (published by grasp_exec on /pincer/trial/event).
std_msgs/Header header
string trial_id
# 1-based attempt number (0 before the first attempt)
uint32 attempt
# check_reach, approach, observe, retrack, descend, close, lift, recheck, release, servo, done
string stage
string message
