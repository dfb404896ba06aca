# Mission supervisor state, latched (transient local), on change and at 1 Hz.
uint8 PHASE_IDLE=0
# started; waiting for the vehicle to be in GUIDED (ArduPilot) / OFFBOARD (PX4)
uint8 PHASE_WAIT_FOR_GUIDED=1
# descending phase (arrives with the descent)
uint8 PHASE_SEARCH=2
uint8 PHASE_FLOW_SURVEY=3
uint8 PHASE_ALIGN_UPWIND=4
uint8 PHASE_DESCEND=5
# in-plume phase
uint8 PHASE_TRACKING=6
uint8 PHASE_SMOKE_LOST=7
# the run ended (smoke lost too long, duration reached, aborted by the operator)
uint8 PHASE_DONE=8
# commanding zero velocity until perception and the link are back
uint8 PHASE_HOLD=9
# a safety limit was hit or a hold lasted too long: zero velocity, the run is over
uint8 PHASE_FAILSAFE=10
# descending phase: the box was lost in the descent; climbing until it is seen again
uint8 PHASE_REACQUIRE=11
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
# why the controller is the one it is (controller/action's switch_reason); empty outside the in-plume phase
string controller_reason
