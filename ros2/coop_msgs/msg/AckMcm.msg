# The answer to an MCM (paper Figs. 1.18, 1.19).

# reason (added; an open list)
uint8 UNSPECIFIED=0
uint8 HOLDING=1
uint8 HIGHER_PRIORITY=2
uint8 CROSSING=3
uint8 OUTDATED_REQUEST=4

ItsPduHeader its_header     # message_id ACK_MCM
uint16 generation_time      # ms modulo 65536
StationType station_type
float64[] current_position  # site frame, metres: [x, y] or [x, y, z]
StationType station_type_destinater
uint32 station_id_destinater  # the requester answered
ManeuverContainer maneuver
bool ack_mcm_response       # true: accepted
uint16 request_id           # added: the request answered
uint8[<=1] reason           # added: why, when the sender says
