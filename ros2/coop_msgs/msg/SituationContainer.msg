# DENM situation container (paper Fig. 1.6).

# information_quality
uint8 UNAVAILABLE=0
uint8 LOWEST=1
uint8 HIGHEST=7

CauseCode cause_code
SubCauseCode sub_cause_code
uint8 information_quality  # 0..7
