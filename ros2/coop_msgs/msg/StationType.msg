# A station's kind (paper Figs. 1.4-1.19). An open list: other values are kept as they are.

uint8 UNKNOWN=0
uint8 PEDESTRIAN=1
uint8 IAV=2
uint8 BEACON=3
uint8 MANUAL_VEHICLE=4  # added

uint8 value
