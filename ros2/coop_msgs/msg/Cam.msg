# Cooperative Awareness Message (paper Figs. 1.3, 1.4): where a station is, sent periodically.

ItsPduHeader its_header     # message_id CAM
uint16 generation_time      # ms modulo 65536
StationType station_type
float64[] current_position  # site frame (x east, y north, z up), metres: [x, y] or [x, y, z]; step 1 mm
Motion[<=1] motion          # added; empty when the sender does not say how it moves
