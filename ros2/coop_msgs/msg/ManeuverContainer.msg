# The intersection and the way through it (paper Figs. 1.17, 1.19).

# direction (an open list)
uint8 STRAIGHT=0
uint8 LEFT=1
uint8 RIGHT=2
uint8 U_TURN=3

uint16 id_intersection  # paper: uint8; widened so that a large site can number all its intersections
uint8 direction
uint8 entry_arm         # added: the arm entered from, as the site map numbers them
