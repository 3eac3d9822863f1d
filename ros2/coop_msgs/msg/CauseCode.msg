# What a DENM is about (paper Fig. 1.6). An open list: other values are kept as they are.

uint8 TRAFFIC_CONDITION=1
uint8 ACCIDENT=2
uint8 OBSTACLE=10  # added
uint8 SLOW_VIA=26
uint8 COLLISION_RISK=97

uint8 value
