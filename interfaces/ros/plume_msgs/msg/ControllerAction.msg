# What an in-plume controller decided for one step.
uint8 ACTION_NONE=0
uint8 ACTION_UP=1
uint8 ACTION_HARD_LEFT=2
uint8 ACTION_LEFT=3
uint8 ACTION_RIGHT=4
uint8 ACTION_HARD_RIGHT=5
uint8 ACTION_DOWN=6
# for the PID controller, which has no discrete action
uint8 ACTION_CONTINUOUS=255
std_msgs/Header header
# the controller that made this command: "pid" or "drl"
string controller
uint8 action
# body-frame FLU velocity command, m/s
float32 forward_mps
float32 left_mps
float32 up_mps
# tracking errors the decision was made on
float32 eh
float32 ev
bool smoke_visible
# policy inference time (DRL), milliseconds; 0 for PID
float32 inference_ms
# what the operator selected: "pid", "drl" or "auto" (which then picks `controller`)
string mode
# the policy's probability of each action, indexed by ACTION_* (DRL); empty for PID
float32[] probabilities
# why `controller` is the active one: the last switch's reason (operator, auto's signal, a policy failure)
string switch_reason
