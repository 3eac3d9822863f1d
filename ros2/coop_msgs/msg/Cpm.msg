# Collective Perception Message (paper Figs. 1.7, 1.8): what a station perceives.
# NumberOfPerceivedObjects (Fig. 1.7) is the length of perceived_objects.

ItsPduHeader its_header     # message_id CPM
uint16 generation_time      # ms modulo 65536
StationType station_type
float64[] current_position  # site frame, metres: [x, y] or [x, y, z]
SensorInformation sensor_information
PerceivedObject[<=128] perceived_objects
