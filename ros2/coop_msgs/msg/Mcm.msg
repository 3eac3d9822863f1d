# Maneuver Coordination Message (paper Figs. 1.16, 1.17): a request to cross an intersection,
# and the crossing's progress.

# phase (added; an open list)
uint8 REQUEST=0
uint8 CROSSING=1
uint8 CLEARED=2
uint8 CANCELLED=3

ItsPduHeader its_header     # message_id MCM
uint16 generation_time      # ms modulo 65536
StationType station_type
float64[] current_position  # site frame, metres: [x, y] or [x, y, z]
ManeuverContainer maneuver
uint16 request_id           # added: names the request across its phases
uint8 phase                 # added
float64 eta                 # added: seconds from generation to the stop line, 0..65.535; step 1 ms
uint8 task_priority         # added
uint8 urgency               # added
