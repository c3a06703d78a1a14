# Every object on the workspace board in one checked camera frame (contour, /pincer/objects).
std_msgs/Header header
# the frame's status, ObjectObservation's constants: STATUS_OK (one or more objects), STATUS_NO_BOARD,
# STATUS_NO_OBJECT or STATUS_LOW_CONTRAST (objects then empty)
uint8 status
string status_text
# largest first
DetectedObject[] objects
# the id of the object /pincer/observation describes in the same frame (the focus, see ObjectFocus; else the
# largest), 0 when none
uint32 observed_id
# board colour model in use (median B, G, R of the board) and the board's share of the image
float32[3] board_bgr
float32 board_fraction
