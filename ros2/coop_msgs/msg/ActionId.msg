# Names a DENM event (added, as ETSI's ActionID): its originating station and sequence number.

uint32 originating_station_id
uint16 sequence_number
