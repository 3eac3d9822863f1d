# The header every coop message starts with (paper Figs. 1.4-1.19, as ETSI's ItsPduHeader).

# message_id
uint8 CAM=1
uint8 DENM=2
uint8 CPM=3
uint8 MCM=4
uint8 ACK_MCM=5

uint8 protocol_version  # 1
uint8 message_id
uint32 station_id       # the sender
