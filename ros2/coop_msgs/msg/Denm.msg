# Decentralized Environmental Notification Message (paper Figs. 1.5, 1.6): an alert.
# The paper puts message_type inside the DENM's header; here it follows the header that
# all five messages share.

# message_type
uint8 TRIGGER=1
uint8 UPDATE=2
uint8 TERMINATE=3

ItsPduHeader its_header  # message_id DENM
uint8 message_type
ManagementContainer management_container
SituationContainer situation_container
