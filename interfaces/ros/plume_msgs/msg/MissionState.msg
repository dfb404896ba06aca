# Mission supervisor state, latched (transient local), on change and at 1 Hz.
uint8 PHASE_IDLE=0
uint8 PHASE_TAKEOFF=1
uint8 PHASE_SEARCH=2
uint8 PHASE_FLOW_SURVEY=3
uint8 PHASE_ALIGN_UPWIND=4
uint8 PHASE_DESCEND=5
uint8 PHASE_IN_PLUME=6
uint8 PHASE_SMOKE_LOST=7
uint8 PHASE_COMPLETE=8
uint8 PHASE_ABORTED=9
std_msgs/Header header
uint8 phase
string phase_name
# "pid", "drl" or "auto(<active>)"; empty outside the in-plume phase
string controller
# why the last transition happened
string reason
float32 altitude_m
bool smoke_visible
float32 time_in_phase_s
# heading the vehicle faces to look upwind (ENU, radians); NaN until surveyed
float32 upwind_heading_rad
