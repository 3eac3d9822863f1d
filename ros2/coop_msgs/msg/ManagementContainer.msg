# DENM management container (paper Fig. 1.6), extended.

# termination
uint8 IS_CANCELLATION=0  # by the originator
uint8 IS_NEGATION=1      # by another station

StationType station_type
uint64 detection_time      # ms since the Unix epoch
float64 distance           # metres, 0..1000; step 1 mm
uint32 validity_duration   # seconds, 0..86400
ActionId action_id         # added
float64[] event_position   # added: site frame, metres, [x, y] or [x, y, z]
uint8[<=1] termination     # added: one value when message_type is TERMINATE, else empty
