# The sub-cause of a collision risk (paper Fig. 1.6). An open list.

uint8 UNAVAILABLE=0
uint8 LONGITUDINAL_COLLISION_RISK=1
uint8 CROSSING_COLLISION_RISK=2
uint8 LATERAL_COLLISION_RISK=3
uint8 INVOLVING_VULNERABLE_USER=4

uint8 value
